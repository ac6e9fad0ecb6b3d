// Helpers shared by the loader tests (included with `#[path]`).
#![allow(dead_code)]

use std::path::PathBuf;

/// The shared assets folder: `$DYNRAY_ASSETS`, else `CARGO_MANIFEST_DIR/../shared/assets`.
pub fn assets() -> PathBuf {
    let mut tried = Vec::new();
    if let Ok(p) = std::env::var("DYNRAY_ASSETS") {
        let p = PathBuf::from(p);
        if p.join("INDEX.md").is_file() {
            return p;
        }
        tried.push(p);
    }
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/assets");
    if p.join("INDEX.md").is_file() {
        return p;
    }
    tried.push(p);
    panic!(
        "the shared assets folder is missing (tried {tried:?}); these tests read the real \
         models from ../shared/assets beside the project, or from $DYNRAY_ASSETS"
    );
}

/// Tiny base64 decoder for data: URIs (independent of the library's).
pub fn b64(s: &str) -> Vec<u8> {
    let mut out = Vec::new();
    let (mut acc, mut bits) = (0u32, 0);
    for c in s.bytes() {
        let v = match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => continue,
        } as u32;
        acc = (acc << 6) | v;
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    out
}

/// Base64 encoder for building hostile test files.
pub fn b64_encode(b: &[u8]) -> String {
    const A: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in b.chunks(3) {
        let n = (c[0] as u32) << 16
            | (*c.get(1).unwrap_or(&0) as u32) << 8
            | *c.get(2).unwrap_or(&0) as u32;
        for i in 0..4 {
            if i <= c.len() {
                s.push(A[(n >> (18 - 6 * i) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}
