//! Texture images for the loaders: PNG and JPEG decoded with the `image` crate into 8-bit sRGB
//! RGBA ([`Image`]), after the declared size has been read from the header and checked against
//! [`MAX_TEXTURE_SIDE`] and the memory budget, so a file that declares a 40000×40000 image costs
//! nothing. A loader that cannot use an image (missing, undecodable, too large) falls back to the
//! material's factors and says so in a warning.

use crate::error::{Error, Result};
use crate::scene::Image;

/// The largest texture side accepted (that of common GPU texture limits); larger images are
/// refused before they are decoded.
pub(crate) const MAX_TEXTURE_SIDE: u32 = 16384;

/// Decodes a PNG or JPEG image (`what` names it in errors).
pub(crate) fn decode(bytes: &[u8], what: &str) -> Result<Image> {
    use image::ImageReader;
    let bad = |why: String| Error::Unsupported(format!("{what}: {why}"));
    let reader = || {
        ImageReader::new(std::io::Cursor::new(bytes))
            .with_guessed_format()
            .map_err(|e| bad(e.to_string()))
    };
    let r = reader()?;
    if r.format().is_none() {
        return Err(bad("not a PNG or JPEG image".into()));
    }
    let (w, h) = r
        .into_dimensions()
        .map_err(|e| bad(format!("unreadable image header: {e}")))?;
    if w == 0 || h == 0 || w > MAX_TEXTURE_SIDE || h > MAX_TEXTURE_SIDE {
        return Err(bad(format!(
            "{w}x{h} image is outside 1..={MAX_TEXTURE_SIDE} per side"
        )));
    }
    // The decoder's buffer (up to 8 bytes a texel for 16-bit RGBA) and the RGBA8 copy.
    let bytes_needed = u64::from(w) * u64::from(h) * 12;
    crate::budget::check(|| what.to_string(), bytes_needed)?;
    let mut r = reader()?;
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(MAX_TEXTURE_SIDE);
    limits.max_image_height = Some(MAX_TEXTURE_SIDE);
    limits.max_alloc = Some(bytes_needed);
    r.limits(limits);
    let img = r
        .decode()
        .map_err(|e| bad(format!("cannot decode: {e}")))?
        .into_rgba8();
    let (width, height) = img.dimensions();
    let texels = img
        .into_raw()
        .chunks_exact(4)
        .map(|c| [c[0], c[1], c[2], c[3]])
        .collect();
    Ok(Image {
        width,
        height,
        texels,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn png(w: u32, h: u32) -> Vec<u8> {
        let mut out = Vec::new();
        let img = image::RgbaImage::from_pixel(w, h, image::Rgba([10, 20, 30, 255]));
        img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)
            .unwrap();
        out
    }

    /// A small PNG decodes; garbage, and a header declaring 40000×40000, are clear errors that
    /// allocate nothing.
    #[test]
    fn decodes_small_and_refuses_huge_or_garbage() {
        let i = decode(&png(3, 2), "t").unwrap();
        assert_eq!((i.width, i.height, i.texels[5]), (3, 2, [10, 20, 30, 255]));
        let e = decode(b"not an image", "t").unwrap_err().to_string();
        assert!(e.contains("not a PNG or JPEG"), "{e}");
        // Patch the IHDR width and height of a 1×1 PNG to 40000, with the chunk's CRC redone.
        let mut huge = png(1, 1);
        huge[16..20].copy_from_slice(&40000u32.to_be_bytes());
        huge[20..24].copy_from_slice(&40000u32.to_be_bytes());
        let crc = crc32(&huge[12..29]);
        huge[29..33].copy_from_slice(&crc.to_be_bytes());
        let e = decode(&huge, "t").unwrap_err().to_string();
        assert!(e.contains("40000x40000"), "{e}");
    }

    /// CRC-32 (ISO 3309, as PNG chunks use it), bit by bit.
    fn crc32(b: &[u8]) -> u32 {
        let mut c = 0xFFFF_FFFFu32;
        for &x in b {
            c ^= u32::from(x);
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    0xEDB8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
        }
        !c
    }
}
