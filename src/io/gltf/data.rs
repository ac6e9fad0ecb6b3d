//! Buffer resolution and accessor decoding for the glTF loader, written against the glTF 2.0
//! specification (§3.6 "Binary data storage", §5.1 "accessor", §3.6.2.4 "Data alignment"), with
//! every byte range checked before it is read: the `gltf` crate's own readers index without
//! bounds checks on malformed files, so they are not used.
//!
//! A buffer comes from the GLB `BIN` chunk, a `data:` URI (base64), or a relative file inside
//! the scene's folder; absolute paths, `..` components and URI schemes are refused and nothing is
//! fetched from the network.

use crate::error::{Error, Result};
use gltf::accessor::{DataType, Dimensions};
use std::path::{Component, Path};

/// Where a loader found problems: the file's path, so every error names it.
pub(crate) struct Ctx<'a> {
    pub path: &'a Path,
}

impl Ctx<'_> {
    pub(crate) fn err(&self, msg: impl Into<String>) -> Error {
        Error::invalid_file(self.path, msg)
    }
}

/// Decodes RFC 4648 base64 (standard alphabet, `=` padding optional, no whitespace allowed
/// except ASCII whitespace, which is skipped).
pub(crate) fn base64_decode(s: &str) -> Option<Vec<u8>> {
    fn val(c: u8) -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => (c - b'A') as u32,
            b'a'..=b'z' => (c - b'a' + 26) as u32,
            b'0'..=b'9' => (c - b'0' + 52) as u32,
            b'+' | b'-' => 62,
            b'/' | b'_' => 63,
            _ => return None,
        })
    }
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len() / 4 * 3 + 3);
    let (mut acc, mut bits) = (0u32, 0u32);
    let mut padding = false;
    for &c in bytes {
        if c.is_ascii_whitespace() {
            continue;
        }
        if c == b'=' {
            padding = true;
            continue;
        }
        if padding {
            return None;
        }
        acc = (acc << 6) | val(c)?;
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    Some(out)
}

/// Decodes `%XX` escapes of a URI reference.
fn percent_decode(s: &str) -> Option<String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = std::str::from_utf8(b.get(i + 1..i + 3)?).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

/// Checks that a relative URI stays inside the scene folder and returns the decoded relative
/// path. Refuses schemes (`http:`, `file:`, ...), absolute paths, drive letters and `..`.
pub(crate) fn safe_relative_uri(ctx: &Ctx, what: &str, uri: &str) -> Result<std::path::PathBuf> {
    let refuse = |why: &str| ctx.err(format!("{what} URI `{uri}` refused: {why}"));
    if let Some(colon) = uri.find(':') {
        let scheme = &uri[..colon];
        if !scheme.is_empty()
            && scheme
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "+-.".contains(c))
        {
            return Err(refuse(
                "URI schemes other than data: are not fetched (no network access)",
            ));
        }
    }
    let decoded = percent_decode(uri).ok_or_else(|| refuse("bad percent-encoding"))?;
    if decoded.starts_with('/') || decoded.starts_with('\\') || decoded.contains('\0') {
        return Err(refuse("absolute paths leave the scene folder"));
    }
    let rel = Path::new(&decoded);
    for c in rel.components() {
        match c {
            Component::Normal(_) | Component::CurDir => {}
            Component::ParentDir => return Err(refuse("`..` leaves the scene folder")),
            Component::RootDir | Component::Prefix(_) => {
                return Err(refuse("absolute paths leave the scene folder"))
            }
        }
    }
    if decoded.split(['/', '\\']).any(|p| p == "..") {
        return Err(refuse("`..` leaves the scene folder"));
    }
    Ok(rel.to_path_buf())
}

/// Loads the bytes of every buffer of the document.
pub(crate) fn load_buffers(
    ctx: &Ctx,
    doc: &gltf::Document,
    mut blob: Option<Vec<u8>>,
    glb: bool,
) -> Result<Vec<Vec<u8>>> {
    let dir = ctx.path.parent().unwrap_or(Path::new(""));
    let mut out = Vec::new();
    for b in doc.buffers() {
        let what = format!("buffer {}", b.index());
        let data = match b.source() {
            gltf::buffer::Source::Bin if !glb => {
                return Err(ctx.err(format!(
                    "{what} has no uri (only the first buffer of a GLB file may omit it, to \
                     refer to the BIN chunk)"
                )))
            }
            gltf::buffer::Source::Bin => blob.take().ok_or_else(|| {
                ctx.err(format!(
                    "{what} refers to the GLB BIN chunk, which is missing (or used twice)"
                ))
            })?,
            gltf::buffer::Source::Uri(uri) => {
                if let Some(rest) = uri.strip_prefix("data:") {
                    let (_, payload) = rest.split_once(";base64,").ok_or_else(|| {
                        ctx.err(format!("{what}: only base64 data: URIs are supported"))
                    })?;
                    base64_decode(payload)
                        .ok_or_else(|| ctx.err(format!("{what}: invalid base64 in data: URI")))?
                } else {
                    let rel = safe_relative_uri(ctx, &what, uri)?;
                    crate::io::read_confined(ctx.path, &what, dir, &rel, Some(b.length()))?
                }
            }
        };
        if data.len() < b.length() {
            return Err(ctx.err(format!(
                "{what} is truncated: {} bytes, byteLength says {}",
                data.len(),
                b.length()
            )));
        }
        out.push(data);
    }
    Ok(out)
}

/// Refuses image URIs that leave the scene folder (before any buffer is read).
pub(crate) fn check_image_uris(ctx: &Ctx, doc: &gltf::Document) -> Result<()> {
    for img in doc.images() {
        if let gltf::image::Source::Uri { uri, .. } = img.source() {
            if !uri.starts_with("data:") {
                safe_relative_uri(ctx, &format!("image {}", img.index()), uri)?;
            }
        }
    }
    Ok(())
}

fn comp_size(t: DataType) -> usize {
    match t {
        DataType::I8 | DataType::U8 => 1,
        DataType::I16 | DataType::U16 => 2,
        DataType::U32 | DataType::F32 => 4,
    }
}

fn comp_count(d: Dimensions) -> usize {
    match d {
        Dimensions::Scalar => 1,
        Dimensions::Vec2 => 2,
        Dimensions::Vec3 => 3,
        Dimensions::Vec4 => 4,
        Dimensions::Mat2 => 4,
        Dimensions::Mat3 => 9,
        Dimensions::Mat4 => 16,
    }
}

/// The bytes of a buffer view, checked against its buffer.
fn view_bytes<'b>(
    ctx: &Ctx,
    buffers: &'b [Vec<u8>],
    view: &gltf::buffer::View,
    what: &str,
) -> Result<&'b [u8]> {
    let buf = buffers
        .get(view.buffer().index())
        .ok_or_else(|| ctx.err(format!("{what}: buffer view uses a missing buffer")))?;
    let end = view.offset().checked_add(view.length());
    match end {
        Some(end) if end <= buf.len() => Ok(&buf[view.offset()..end]),
        _ => Err(ctx.err(format!(
            "{what}: buffer view {} (offset {}, length {}) exceeds buffer {} ({} bytes)",
            view.index(),
            view.offset(),
            view.length(),
            view.buffer().index(),
            buf.len()
        ))),
    }
}

/// Reads one component at `b` as f64 (raw, not normalised).
#[inline]
fn read_comp(t: DataType, b: &[u8]) -> f64 {
    match t {
        DataType::I8 => b[0] as i8 as f64,
        DataType::U8 => b[0] as f64,
        DataType::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
        DataType::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
        DataType::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
        DataType::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
    }
}

#[inline]
fn normalise(t: DataType, v: f64) -> f64 {
    match t {
        DataType::I8 => (v / 127.0).max(-1.0),
        DataType::U8 => v / 255.0,
        DataType::I16 => (v / 32767.0).max(-1.0),
        DataType::U16 => v / 65535.0,
        DataType::U32 => v / 4294967295.0,
        DataType::F32 => v,
    }
}

/// Decodes `count` elements of `n` components from `bytes` at `offset` with `stride`, after
/// checking the range. Matrix columns of 1- and 2-byte components are padded to 4 bytes.
#[allow(clippy::too_many_arguments)]
fn decode_into(
    ctx: &Ctx,
    what: &str,
    bytes: &[u8],
    offset: usize,
    stride: Option<usize>,
    count: usize,
    t: DataType,
    dims: Dimensions,
    out: &mut Vec<f64>,
) -> Result<()> {
    let cs = comp_size(t);
    let n = comp_count(dims);
    // Matrix column padding (spec §3.6.2.4): columns start on 4-byte boundaries.
    let (cols, rows) = match dims {
        Dimensions::Mat2 => (2, 2),
        Dimensions::Mat3 => (3, 3),
        Dimensions::Mat4 => (4, 4),
        _ => (1, n),
    };
    let col_bytes = if cols > 1 {
        (rows * cs).div_ceil(4) * 4
    } else {
        rows * cs
    };
    let elem = col_bytes * cols;
    let stride = stride.unwrap_or(elem);
    if stride < elem && count > 1 {
        return Err(ctx.err(format!(
            "{what}: byteStride {stride} is smaller than the element size {elem}"
        )));
    }
    if count == 0 {
        return Ok(());
    }
    let last = stride
        .checked_mul(count - 1)
        .and_then(|x| x.checked_add(offset))
        .and_then(|x| x.checked_add(elem));
    match last {
        Some(end) if end <= bytes.len() => {}
        _ => {
            return Err(ctx.err(format!(
                "{what}: {count} elements of {elem} bytes at offset {offset} (stride {stride}) \
                 exceed the buffer view's {} bytes",
                bytes.len()
            )))
        }
    }
    out.reserve(count * n);
    for i in 0..count {
        let e = offset + i * stride;
        for c in 0..cols {
            for r in 0..rows {
                let p = e + c * col_bytes + r * cs;
                out.push(read_comp(t, &bytes[p..p + cs]));
            }
        }
    }
    Ok(())
}

/// Decodes an accessor into f64 components (`count × components`), raw integers kept as they
/// are (`normalized` applied only when `apply_normalized`). Sparse accessors are supported.
fn read_raw(
    ctx: &Ctx,
    buffers: &[Vec<u8>],
    acc: &gltf::Accessor,
    what: &str,
    apply_normalized: bool,
) -> Result<Vec<f64>> {
    let what = format!("{what} (accessor {})", acc.index());
    let (t, dims, count) = (acc.data_type(), acc.dimensions(), acc.count());
    let n = comp_count(dims);
    let total = count
        .checked_mul(n)
        .filter(|&x| x <= (1 << 31))
        .ok_or_else(|| ctx.err(format!("{what}: count {count} is too large")))?;
    let mut out = Vec::new();
    match acc.view() {
        Some(view) => {
            let bytes = view_bytes(ctx, buffers, &view, &what)?;
            decode_into(
                ctx,
                &what,
                bytes,
                acc.offset(),
                view.stride(),
                count,
                t,
                dims,
                &mut out,
            )?;
        }
        None => out.resize(total, 0.0),
    }
    if let Some(sp) = acc.sparse() {
        let sc = sp.count();
        if sc > count {
            return Err(ctx.err(format!(
                "{what}: sparse count {sc} exceeds the accessor count {count}"
            )));
        }
        let idx = sp.indices();
        let it = match idx.index_type() {
            gltf::accessor::sparse::IndexType::U8 => DataType::U8,
            gltf::accessor::sparse::IndexType::U16 => DataType::U16,
            gltf::accessor::sparse::IndexType::U32 => DataType::U32,
        };
        let mut indices = Vec::new();
        let ib = view_bytes(ctx, buffers, &idx.view(), &what)?;
        decode_into(
            ctx,
            &what,
            ib,
            idx.offset(),
            None,
            sc,
            it,
            Dimensions::Scalar,
            &mut indices,
        )?;
        let vals = sp.values();
        let vb = view_bytes(ctx, buffers, &vals.view(), &what)?;
        let mut values = Vec::new();
        decode_into(
            ctx,
            &what,
            vb,
            vals.offset(),
            None,
            sc,
            t,
            dims,
            &mut values,
        )?;
        for (k, &i) in indices.iter().enumerate() {
            let i = i as usize;
            if i >= count {
                return Err(ctx.err(format!(
                    "{what}: sparse index {i} is beyond the accessor count {count}"
                )));
            }
            out[i * n..(i + 1) * n].copy_from_slice(&values[k * n..(k + 1) * n]);
        }
    }
    if apply_normalized && acc.normalized() {
        for v in &mut out {
            *v = normalise(t, *v);
        }
    }
    Ok(out)
}

/// Float components of an accessor (normalised integers converted), all required finite.
/// `dims` lists the accepted element types.
pub(crate) fn read_f32(
    ctx: &Ctx,
    buffers: &[Vec<u8>],
    acc: &gltf::Accessor,
    what: &str,
    dims: &[Dimensions],
) -> Result<Vec<f32>> {
    if !dims.contains(&acc.dimensions()) {
        return Err(ctx.err(format!(
            "{what} (accessor {}): element type {:?}, expected one of {dims:?}",
            acc.index(),
            acc.dimensions()
        )));
    }
    if acc.data_type() != DataType::F32 && !acc.normalized() && acc.data_type() == DataType::U32 {
        return Err(ctx.err(format!(
            "{what} (accessor {}): unsigned int components cannot hold floats",
            acc.index()
        )));
    }
    let raw = read_raw(ctx, buffers, acc, what, true)?;
    let mut out = Vec::with_capacity(raw.len());
    for (i, &v) in raw.iter().enumerate() {
        let f = v as f32;
        if !f.is_finite() {
            return Err(ctx.err(format!(
                "{what} (accessor {}): component {i} is not finite ({v})",
                acc.index()
            )));
        }
        out.push(f);
    }
    Ok(out)
}

/// Unsigned integer components of an accessor (indices, joints).
pub(crate) fn read_u32(
    ctx: &Ctx,
    buffers: &[Vec<u8>],
    acc: &gltf::Accessor,
    what: &str,
    dims: Dimensions,
) -> Result<Vec<u32>> {
    if acc.dimensions() != dims {
        return Err(ctx.err(format!(
            "{what} (accessor {}): element type {:?}, expected {dims:?}",
            acc.index(),
            acc.dimensions()
        )));
    }
    if !matches!(
        acc.data_type(),
        DataType::U8 | DataType::U16 | DataType::U32
    ) {
        return Err(ctx.err(format!(
            "{what} (accessor {}): component type {:?}, expected an unsigned integer type",
            acc.index(),
            acc.data_type()
        )));
    }
    Ok(read_raw(ctx, buffers, acc, what, false)?
        .into_iter()
        .map(|v| v as u32)
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_roundtrip_known_vectors() {
        assert_eq!(base64_decode("").unwrap(), b"");
        assert_eq!(base64_decode("Zg==").unwrap(), b"f");
        assert_eq!(base64_decode("Zm8=").unwrap(), b"fo");
        assert_eq!(base64_decode("Zm9v").unwrap(), b"foo");
        assert_eq!(base64_decode("Zm9vYmFy").unwrap(), b"foobar");
        assert!(base64_decode("Zm9v!").is_none());
        assert!(base64_decode("Zg==Zg").is_none());
    }

    #[test]
    fn uris_leaving_the_folder_are_refused() {
        let p = Path::new("/tmp/scene.gltf");
        let ctx = Ctx { path: p };
        for bad in [
            "../../etc/passwd",
            "/etc/passwd",
            "a/../../b.bin",
            "%2e%2e/x.bin",
            "http://example.com/x.bin",
            "file:///etc/passwd",
            "C:/x.bin",
        ] {
            assert!(safe_relative_uri(&ctx, "buffer 0", bad).is_err(), "{bad}");
        }
        for good in ["a.bin", "sub/a%20b.bin", "./a.bin"] {
            assert!(safe_relative_uri(&ctx, "buffer 0", good).is_ok(), "{good}");
        }
    }
}
