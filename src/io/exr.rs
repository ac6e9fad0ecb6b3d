//! OpenEXR output with standard channel names: `R,G,B,A` (f32), `Z` (f32), `N.X,N.Y,N.Z` (f32),
//! `tri_id` and `mesh_id` (32-bit unsigned integers). Only the film's channels are written.
//! Also an 8-bit PNG preview of the colour channels.

use super::write_atomic;
use crate::error::{Error, Result};
use crate::render::Film;
use exr::prelude::*;
use std::path::Path;

fn exr_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Image {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Writes `film` to `path` as a single-part scanline EXR (ZIP compression), atomically.
pub fn write_exr(path: &Path, film: &Film) -> Result<()> {
    let (w, h) = (film.width as usize, film.height as usize);
    let mut channels: Vec<AnyChannel<FlatSamples>> = Vec::new();
    if let Some(c) = &film.color {
        for (i, name) in ["R", "G", "B", "A"].into_iter().enumerate() {
            channels.push(AnyChannel::new(
                name,
                FlatSamples::F32(c.iter().map(|p| p[i]).collect()),
            ));
        }
    }
    if let Some(z) = &film.depth {
        channels.push(AnyChannel::new("Z", FlatSamples::F32(z.clone())));
    }
    if let Some(n) = &film.normal {
        for (i, name) in ["N.X", "N.Y", "N.Z"].into_iter().enumerate() {
            channels.push(AnyChannel::new(
                name,
                FlatSamples::F32(n.iter().map(|p| p[i]).collect()),
            ));
        }
    }
    if let Some(ids) = &film.tri_id {
        channels.push(AnyChannel::new("tri_id", FlatSamples::U32(ids.clone())));
    }
    if let Some(ids) = &film.mesh_id {
        channels.push(AnyChannel::new("mesh_id", FlatSamples::U32(ids.clone())));
    }
    if channels.is_empty() {
        return Err(Error::arg("aov", "the film holds no channel"));
    }
    let layer = Layer::new(
        (w, h),
        LayerAttributes::default(),
        Encoding::FAST_LOSSLESS,
        AnyChannels::sort(channels.into()),
    );
    let image = Image::from_layer(layer);
    write_atomic(path, |tmp| {
        image.write().to_file(tmp).map_err(|e| exr_err(path, e))
    })
}

/// Writes the colour channels of `film` as an 8-bit RGBA PNG, atomically.
pub fn write_png(path: &Path, film: &Film) -> Result<()> {
    let rgba = film
        .color_rgba8()
        .ok_or_else(|| Error::arg("preview", "the film has no colour channel"))?;
    write_atomic(path, |tmp| {
        let file = std::fs::File::create(tmp).map_err(|e| Error::io(tmp, e))?;
        let enc = image::codecs::png::PngEncoder::new(std::io::BufWriter::new(file));
        use image::ImageEncoder;
        enc.write_image(
            &rgba,
            film.width,
            film.height,
            image::ExtendedColorType::Rgba8,
        )
        .map_err(|e| exr_err(path, e))
    })
}
