//! The container stage of the glTF loader: reading the file, the GLB header and chunks (glTF 2.0
//! specification §4.4 "GLB file format specification"), and the JSON, parsed as tolerantly as
//! the specification allows before the `gltf` crate sees it.
//!
//! - The file is opened as a regular file only, and a GLB's declared length is checked against
//!   the file's size before anything past the 12-byte header is read (a 2 GB sparse file with a
//!   bad magic costs 12 bytes, not 2 GB).
//! - GLB errors are named: the magic, the version, a chunk that runs past the end of the file,
//!   a first chunk that is not JSON. Chunks of unknown type are skipped (§4.4.3.1).
//! - The JSON is read into a `serde_json::Value` first and normalised where strict typed
//!   parsing refuses valid files: numbers with an integral value written as `1.0` become
//!   integers (JSON has one number type), and `extras` (which may hold any JSON value, §3.12,
//!   but which the loader never reads) are dropped. `asset.version` must be 2.x (glTF 1.0 is
//!   refused by version, not parsed as 2.0), and images must name a `uri` or a `bufferView` with
//!   a `mimeType` (§5.17), which the `gltf` crate assumes without checking.

use super::data::Ctx;
use crate::error::{Error, Result};
use serde_json::Value;
use std::io::Read;
use std::path::Path;

const GLB_MAGIC: &[u8; 4] = b"glTF";
const CHUNK_JSON: u32 = 0x4E4F_534A;
const CHUNK_BIN: u32 = 0x004E_4942;

/// The parsed container: the JSON root and the GLB `BIN` chunk, if any.
pub(crate) struct Container {
    pub root: gltf::json::Root,
    pub blob: Option<Vec<u8>>,
    /// The file is a GLB (only then may a buffer without `uri` refer to the `BIN` chunk).
    pub glb: bool,
}

/// Reads a scene file: a regular file only; a GLB's declared length checked against the file
/// size before it is read, then exactly that many bytes read.
pub(crate) fn read_file(path: &Path) -> Result<Vec<u8>> {
    let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let meta = f.metadata().map_err(|e| Error::io(path, e))?;
    if !meta.is_file() {
        return Err(Error::invalid_file(path, "not a regular file"));
    }
    let size = meta.len();
    let mut head = [0u8; 12];
    let n = read_up_to(&mut f, &mut head).map_err(|e| Error::io(path, e))?;
    let ctx = Ctx { path };
    if n == 12 && &head[..4] == GLB_MAGIC {
        let (_, length) = glb_header(&ctx, &head, size)?;
        let mut bytes = head.to_vec();
        bytes.resize(length as usize, 0);
        f.read_exact(&mut bytes[12..])
            .map_err(|e| Error::io(path, e))?;
        return Ok(bytes);
    }
    if is_glb_name(path) {
        return Err(ctx.err(format!(
            "GLB magic is not 'glTF' (the file starts with {:02x?})",
            &head[..n.min(4)]
        )));
    }
    crate::budget::check(|| format!("reading {}", path.display()), size)?;
    let mut bytes = head[..n].to_vec();
    f.read_to_end(&mut bytes).map_err(|e| Error::io(path, e))?;
    Ok(bytes)
}

fn read_up_to(f: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match f.read(&mut buf[n..])? {
            0 => break,
            k => n += k,
        }
    }
    Ok(n)
}

fn is_glb_name(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("glb"))
}

/// Checks a GLB header against the file's `size`: magic, version 2, a declared length that
/// fits. Returns (version, length).
fn glb_header(ctx: &Ctx, head: &[u8], size: u64) -> Result<(u32, u32)> {
    if head.len() < 12 {
        return Err(ctx.err(format!(
            "GLB header is {} bytes, shorter than 12",
            head.len()
        )));
    }
    if &head[..4] != GLB_MAGIC {
        return Err(ctx.err("GLB magic is not 'glTF'"));
    }
    let version = u32::from_le_bytes([head[4], head[5], head[6], head[7]]);
    if version != 2 {
        return Err(ctx.err(format!(
            "GLB version {version} is not supported (only version 2)"
        )));
    }
    let length = u32::from_le_bytes([head[8], head[9], head[10], head[11]]);
    if (length as u64) > size {
        return Err(ctx.err(format!(
            "GLB header declares {length} bytes but the file has {size}"
        )));
    }
    if length < 12 {
        return Err(ctx.err(format!(
            "GLB header declares {length} bytes, less than its own 12"
        )));
    }
    Ok((version, length))
}

/// Splits a GLB into its JSON chunk and optional `BIN` chunk.
fn glb_chunks<'b>(ctx: &Ctx, bytes: &'b [u8]) -> Result<(&'b [u8], Option<&'b [u8]>)> {
    let (_, length) = glb_header(ctx, bytes, bytes.len() as u64)?;
    let body = &bytes[..length as usize];
    let (mut at, mut index) = (12usize, 0usize);
    let (mut json, mut bin) = (None, None);
    while at < body.len() {
        let Some(h) = body.get(at..at + 8) else {
            return Err(ctx.err(format!(
                "chunk {index} header runs past the end of the file (at byte {at})"
            )));
        };
        let len = u32::from_le_bytes([h[0], h[1], h[2], h[3]]) as usize;
        let kind = u32::from_le_bytes([h[4], h[5], h[6], h[7]]);
        let Some(data) = body.get(at + 8..(at + 8).saturating_add(len)) else {
            return Err(ctx.err(format!(
                "chunk {index} runs past the end of the file ({len} bytes at byte {})",
                at + 8
            )));
        };
        match (index, kind) {
            (0, CHUNK_JSON) => json = Some(data),
            (0, _) => {
                return Err(ctx.err(format!(
                    "chunk 0 is of type {kind:#010x}, not JSON as GLB requires"
                )))
            }
            (1, CHUNK_BIN) => bin = Some(data),
            // Unknown chunk types are ignored (§4.4.3.1).
            _ => {}
        }
        at += 8 + len.div_ceil(4) * 4;
        index += 1;
    }
    let json = json.ok_or_else(|| ctx.err("GLB has no JSON chunk"))?;
    Ok((json, bin))
}

/// Parses a `.gltf` / `.glb` file's bytes into the JSON root and the `BIN` chunk.
pub(crate) fn parse(ctx: &Ctx, bytes: &[u8]) -> Result<Container> {
    let glb = bytes.starts_with(GLB_MAGIC) || is_glb_name(ctx.path);
    let (json, blob) = if glb {
        glb_chunks(ctx, bytes)?
    } else {
        (bytes, None)
    };
    let json = json.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(json);
    if json.iter().find(|b| !b.is_ascii_whitespace()) != Some(&b'{') {
        return Err(ctx.err("not a valid glTF file: the JSON does not start with `{`"));
    }
    let mut value: Value = serde_json::from_slice(json)
        .map_err(|e| ctx.err(format!("not a valid glTF file: invalid JSON: {e}")))?;
    check_version(ctx, &value)?;
    normalise(&mut value);
    check_images(ctx, &value)?;
    let root: gltf::json::Root =
        serde_json::from_value(value).map_err(|e| ctx.err(format!("not valid glTF 2.0: {e}")))?;
    Ok(Container {
        root,
        blob: blob.map(<[u8]>::to_vec),
        glb,
    })
}

/// `asset.version` (and `asset.minVersion`) must be 2.x.
fn check_version(ctx: &Ctx, v: &Value) -> Result<()> {
    let asset = v
        .get("asset")
        .ok_or_else(|| ctx.err("not glTF 2.0: no `asset` object"))?;
    let version = asset
        .get("version")
        .and_then(Value::as_str)
        .ok_or_else(|| ctx.err("not glTF 2.0: `asset.version` is missing"))?;
    let major = |s: &str| s.split('.').next().and_then(|m| m.parse::<u32>().ok());
    if major(version) != Some(2) {
        return Err(Error::Unsupported(format!(
            "{}: glTF version {version} is not supported (only glTF 2.x)",
            ctx.path.display()
        )));
    }
    if let Some(min) = asset.get("minVersion").and_then(Value::as_str) {
        if major(min) != Some(2) || min.split('.').nth(1).is_some_and(|m| m != "0") {
            return Err(Error::Unsupported(format!(
                "{}: the file needs glTF {min} or later (this loader reads 2.0)",
                ctx.path.display()
            )));
        }
    }
    Ok(())
}

/// Integral floats become integers; `extras` are dropped (never read).
fn normalise(v: &mut Value) {
    match v {
        Value::Number(n) if !n.is_i64() && !n.is_u64() => {
            if let Some(f) = n.as_f64() {
                if f.fract() == 0.0 && f.abs() < 9.0e15 {
                    *v = if f >= 0.0 {
                        Value::from(f as u64)
                    } else {
                        Value::from(f as i64)
                    };
                }
            }
        }
        Value::Array(a) => a.iter_mut().for_each(normalise),
        Value::Object(o) => {
            o.remove("extras");
            o.values_mut().for_each(normalise);
        }
        _ => {}
    }
}

/// Every image names a `uri`, or a `bufferView` with a `mimeType` (§5.17).
fn check_images(ctx: &Ctx, v: &Value) -> Result<()> {
    let Some(images) = v.get("images") else {
        return Ok(());
    };
    let images = images
        .as_array()
        .ok_or_else(|| ctx.err("invalid glTF: `images` is not an array"))?;
    for (i, img) in images.iter().enumerate() {
        let has = |k: &str| img.get(k).is_some_and(|x| !x.is_null());
        match (has("uri"), has("bufferView")) {
            (true, true) => {
                return Err(ctx.err(format!(
                    "invalid glTF: images[{i}] has both a uri and a bufferView"
                )))
            }
            (false, false) => {
                return Err(ctx.err(format!(
                    "invalid glTF: images[{i}] has neither a uri nor a bufferView"
                )))
            }
            (false, true) if !has("mimeType") => {
                return Err(ctx.err(format!(
                    "invalid glTF: images[{i}] has a bufferView but no mimeType"
                )))
            }
            _ => {}
        }
        if img.get("uri").is_some_and(|u| !u.is_string()) {
            return Err(ctx.err(format!("invalid glTF: images[{i}].uri is not a string")));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn glb(version: u32, chunks: &[(u32, &[u8])], declared: Option<u32>) -> Vec<u8> {
        let mut body = Vec::new();
        for (kind, data) in chunks {
            body.extend_from_slice(&(data.len() as u32).to_le_bytes());
            body.extend_from_slice(&kind.to_le_bytes());
            body.extend_from_slice(data);
            while !body.len().is_multiple_of(4) {
                body.push(b' ');
            }
        }
        let mut out = b"glTF".to_vec();
        out.extend_from_slice(&version.to_le_bytes());
        let len = declared.unwrap_or(12 + body.len() as u32);
        out.extend_from_slice(&len.to_le_bytes());
        out.extend_from_slice(&body);
        out
    }

    fn err(bytes: &[u8]) -> String {
        let ctx = Ctx {
            path: Path::new("x.glb"),
        };
        match parse(&ctx, bytes) {
            Ok(_) => "ok".into(),
            Err(e) => e.to_string(),
        }
    }

    const MIN: &[u8] = br#"{"asset":{"version":"2.0"}}"#;

    #[test]
    fn glb_header_errors_are_named() {
        assert!(err(b"glTX\x02\0\0\0\x0c\0\0\0").contains("GLB magic is not 'glTF'"));
        assert!(err(&glb(1, &[(CHUNK_JSON, MIN)], None)).contains("GLB version 1 is not supported"));
        let mut long = glb(2, &[(CHUNK_JSON, MIN)], None);
        long[12] = 200;
        assert!(
            err(&long).contains("chunk 0 runs past the end of the file"),
            "{}",
            err(&long)
        );
        assert!(err(&glb(2, &[(CHUNK_JSON, MIN)], Some(4000))).contains("declares 4000 bytes"));
        assert!(err(&glb(2, &[(CHUNK_BIN, MIN)], None)).contains("not JSON"));
        assert_eq!(
            err(&glb(2, &[(CHUNK_JSON, MIN), (0x1234, b"skip")], None)),
            "ok"
        );
        assert_eq!(
            err(&glb(2, &[(CHUNK_JSON, MIN), (CHUNK_BIN, b"data")], None)),
            "ok"
        );
    }

    #[test]
    fn tolerant_json_and_versions() {
        let p = |s: &str| {
            let ctx = Ctx {
                path: Path::new("x.gltf"),
            };
            parse(&ctx, s.as_bytes())
                .map(|_| ())
                .map_err(|e| e.to_string())
        };
        assert!(p(r#"{"asset":{"version":"2.0"},"scene":0.0,"scenes":[{"nodes":[]}]}"#).is_ok());
        assert!(p(r#"{"asset":{"version":"2.0","extras":7},"nodes":[{"extras":"x"}]}"#).is_ok());
        let v1 = p(r#"{"asset":{"version":"1.0"}}"#).unwrap_err();
        assert!(v1.contains("glTF version 1.0 is not supported"), "{v1}");
        assert!(p(r#"{"asset":{"version":"2.0","minVersion":"2.1"}}"#).is_err());
        let img = p(r#"{"asset":{"version":"2.0"},"images":[{}]}"#).unwrap_err();
        assert!(img.contains("images[0] has neither"), "{img}");
        assert!(p(r#"{"asset":{"version":"2.0"},"images":[{"bufferView":0}]}"#).is_err());
        assert!(p("  [1]").unwrap_err().contains("does not start with"));
    }
}
