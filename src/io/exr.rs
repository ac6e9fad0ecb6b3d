//! OpenEXR output with standard channel names: `R,G,B,A` (f32), `Z` (f32), `N.X,N.Y,N.Z` (f32),
//! `tri_id` and `mesh_id` (32-bit unsigned integers). Only the film's channels are written.
//! Also an 8-bit PNG preview of the colour channels.
//!
//! Completion marker: every EXR carries a header attribute `dynray.checksum` (a 16-digit hex
//! string), a 64-bit hash of the whole file computed with the attribute's 16 digits read as
//! `0`. A frame counts as complete ([`check_exr`]) only when the hash matches, so a truncated,
//! zero-length or overwritten file is re-rendered on resume; the header then gives the size and
//! channels to compare with the job's.

use super::{write_atomic, write_bytes_atomic};
use crate::error::{Error, Result};
use crate::render::Aovs;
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
#[non_exhaustive]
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
    if let Some(uv) = &film.uv {
        for (i, name) in ["uv.U", "uv.V"].into_iter().enumerate() {
            channels.push(AnyChannel::new(
                name,
                FlatSamples::F32(uv.iter().map(|p| p[i]).collect()),
            ));
        }
    }
    if channels.is_empty() {
        return Err(Error::arg("aov", "the film holds no channel"));
    }
    let mut attributes = LayerAttributes::default();
    attributes.other.insert(
        Text::from(CHECKSUM_ATTR),
        AttributeValue::Text(Text::from(CHECKSUM_PLACEHOLDER)),
    );
    let layer = Layer::new(
        (w, h),
        attributes,
        compression.encoding(),
        AnyChannels::sort(channels.into()),
    );
    let image = Image::from_layer(layer);
    let mut bytes = std::io::Cursor::new(Vec::new());
    image
        .write()
        .to_buffered(&mut bytes)
        .map_err(|e| exr_err(path, e))?;
    let mut bytes = bytes.into_inner();
    let at = checksum_offset(&bytes)
        .ok_or_else(|| exr_err(path, "the checksum attribute was not written"))?;
    let sum = format!("{:016x}", file_hash(&bytes));
    bytes[at..at + 16].copy_from_slice(sum.as_bytes());
    write_bytes_atomic(path, &bytes)
}

/// Name of the completion-marker attribute.
const CHECKSUM_ATTR: &str = "dynray.checksum";
/// Its value while the hash is computed.
const CHECKSUM_PLACEHOLDER: &str = "0000000000000000";

/// Where the 16 hex digits of the checksum attribute start: the attribute is
/// `name\0 string\0 <i32 16> <16 bytes>` inside the header (the first 64 KiB).
fn checksum_offset(bytes: &[u8]) -> Option<usize> {
    let mut key = Vec::with_capacity(32);
    key.extend_from_slice(CHECKSUM_ATTR.as_bytes());
    key.extend_from_slice(b"\0string\0");
    key.extend_from_slice(&16i32.to_le_bytes());
    let head = &bytes[..bytes.len().min(1 << 16)];
    let at = head.windows(key.len()).position(|w| w == key.as_slice())? + key.len();
    (at + 16 <= bytes.len()).then_some(at)
}

/// A 64-bit hash of `bytes`, 8 bytes a step (corruption detection, not cryptographic).
fn file_hash(bytes: &[u8]) -> u64 {
    let mut h = 0x243F_6A88_85A3_08D3u64 ^ bytes.len() as u64;
    let mut words = bytes.chunks_exact(8);
    for w in &mut words {
        let mut b = [0u8; 8];
        b.copy_from_slice(w);
        h = (h ^ u64::from_le_bytes(b))
            .wrapping_mul(0x9E37_79B9_7F4A_7C15)
            .rotate_left(29);
    }
    for &b in words.remainder() {
        h = (h ^ b as u64).wrapping_mul(0x100_0000_01B3).rotate_left(7);
    }
    h ^ (h >> 31)
}

/// The channel names an EXR of `aovs` holds, sorted as the file stores them.
pub fn channel_names(aovs: &Aovs) -> Vec<&'static str> {
    let mut v = Vec::new();
    if aovs.color {
        v.extend(["R", "G", "B", "A"]);
    }
    if aovs.depth {
        v.push("Z");
    }
    if aovs.normal {
        v.extend(["N.X", "N.Y", "N.Z"]);
    }
    if aovs.tri_id {
        v.push("tri_id");
    }
    if aovs.mesh_id {
        v.push("mesh_id");
    }
    if aovs.albedo {
        v.extend(["albedo.R", "albedo.G", "albedo.B"]);
    }
    if aovs.shading_normal {
        v.extend(["Ns.X", "Ns.Y", "Ns.Z"]);
    }
    if aovs.visibility {
        v.push("visibility");
    }
    if aovs.uv {
        v.extend(["uv.U", "uv.V"]);
    }
    v.sort_unstable();
    v
}

/// Reads `path` whole if it is a regular file of at most `max_len` bytes.
fn read_regular(path: &Path, max_len: u64) -> std::result::Result<Vec<u8>, String> {
    let meta = std::fs::symlink_metadata(path).map_err(|e| e.to_string())?;
    if !meta.is_file() {
        return Err("not a regular file".into());
    }
    if meta.len() == 0 {
        return Err("empty".into());
    }
    if meta.len() > max_len {
        return Err(format!(
            "{} bytes, more than such a frame can take",
            meta.len()
        ));
    }
    std::fs::read(path).map_err(|e| e.to_string())
}

/// Whether `path` is a complete EXR of this job: a regular file whose completion marker
/// (`dynray.checksum`, see the module docs) matches its bytes, of `width × height` pixels with
/// exactly the channels of `aovs`. `Err` says why not (missing, truncated, other size, ...).
pub fn check_exr(
    path: &Path,
    width: u32,
    height: u32,
    aovs: &Aovs,
) -> std::result::Result<(), String> {
    let raw = width as u64 * height as u64 * channel_names(aovs).len() as u64 * 4;
    let mut bytes = read_regular(path, raw * 2 + (1 << 20))?;
    let at = checksum_offset(&bytes).ok_or("no completion marker (not written by dynray)")?;
    let stored = std::str::from_utf8(&bytes[at..at + 16])
        .ok()
        .and_then(|s| u64::from_str_radix(s, 16).ok())
        .ok_or("unreadable completion marker")?;
    bytes[at..at + 16].copy_from_slice(CHECKSUM_PLACEHOLDER.as_bytes());
    if file_hash(&bytes) != stored {
        return Err("checksum mismatch (truncated or corrupt)".into());
    }
    let meta = exr::meta::MetaData::read_from_buffered(std::io::Cursor::new(&bytes), false)
        .map_err(|e| format!("unreadable header: {e}"))?;
    let [header] = meta.headers.as_slice() else {
        return Err(format!("{} parts, expected 1", meta.headers.len()));
    };
    let size = header.layer_size;
    if (size.0, size.1) != (width as usize, height as usize) {
        return Err(format!("{}x{}, expected {width}x{height}", size.0, size.1));
    }
    let mut names: Vec<String> = header
        .channels
        .list
        .iter()
        .map(|c| c.name.to_string())
        .collect();
    names.sort_unstable();
    if names != channel_names(aovs) {
        return Err(format!(
            "channels {names:?}, expected {:?}",
            channel_names(aovs)
        ));
    }
    Ok(())
}

/// Whether `path` is a complete PNG preview of `width × height` pixels (it decodes whole).
pub fn check_png(path: &Path, width: u32, height: u32) -> std::result::Result<(), String> {
    let bytes = read_regular(path, width as u64 * height as u64 * 8 + (1 << 20))?;
    let img = image::load_from_memory_with_format(&bytes, image::ImageFormat::Png)
        .map_err(|e| format!("does not decode: {e}"))?;
    if (img.width(), img.height()) != (width, height) {
        return Err(format!(
            "{}x{}, expected {width}x{height}",
            img.width(),
            img.height()
        ));
    }
    Ok(())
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
