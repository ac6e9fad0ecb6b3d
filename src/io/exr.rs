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

/// EXR compression of [`write_exr_with`]. All are lossless.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ExrCompression {
    /// Run-length encoding in 64×64 tiles: fast, mild compression (the default).
    #[default]
    Rle,
    /// zlib over blocks of 16 scan lines: small files, slowest to write.
    Zip,
    /// Wavelet + Huffman in 256×256 tiles: small files for smooth colour, moderate speed.
    Piz,
    /// No compression, scan lines: fastest to write, largest files.
    None,
}

impl ExrCompression {
    /// Every variant, with its name as [`ExrCompression::parse`] takes it.
    pub const ALL: [(&'static str, ExrCompression); 4] = [
        ("rle", ExrCompression::Rle),
        ("zip", ExrCompression::Zip),
        ("piz", ExrCompression::Piz),
        ("none", ExrCompression::None),
    ];

    /// The variant named `s` (`rle`, `zip`, `piz`, `none`).
    pub fn parse(s: &str) -> Result<Self> {
        Self::ALL
            .iter()
            .find(|(n, _)| *n == s)
            .map(|&(_, c)| c)
            .ok_or_else(|| {
                Error::arg(
                    "compression",
                    format!("`{s}` is not one of rle, zip, piz, none"),
                )
            })
    }

    fn encoding(self) -> Encoding {
        match self {
            ExrCompression::Rle => Encoding::FAST_LOSSLESS,
            ExrCompression::Zip => Encoding::SMALL_LOSSLESS,
            ExrCompression::Piz => Encoding::SMALL_FAST_LOSSLESS,
            ExrCompression::None => Encoding::UNCOMPRESSED,
        }
    }
}

/// Writes `film` to `path` as a single-part EXR with RLE compression in 64×64 tiles,
/// atomically ([`write_exr_with`] chooses the compression).
pub fn write_exr(path: &Path, film: &Film) -> Result<()> {
    write_exr_with(path, film, ExrCompression::default())
}

/// Writes `film` to `path` as a single-part EXR with `compression`, atomically.
pub fn write_exr_with(path: &Path, film: &Film, compression: ExrCompression) -> Result<()> {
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
    for (prefix, v) in [("albedo", &film.albedo), ("Ns", &film.shading_normal)] {
        if let Some(v) = v {
            let names: [&str; 3] = if prefix == "albedo" {
                ["albedo.R", "albedo.G", "albedo.B"]
            } else {
                ["Ns.X", "Ns.Y", "Ns.Z"]
            };
            for (i, name) in names.into_iter().enumerate() {
                channels.push(AnyChannel::new(
                    name,
                    FlatSamples::F32(v.iter().map(|p| p[i]).collect()),
                ));
            }
        }
    }
    if let Some(vis) = &film.visibility {
        channels.push(AnyChannel::new("visibility", FlatSamples::F32(vis.clone())));
    }
    if channels.is_empty() {
        return Err(Error::arg("aov", "the film holds no channel"));
    }
    let layer = Layer::new(
        (w, h),
        LayerAttributes::default(),
        compression.encoding(),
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
