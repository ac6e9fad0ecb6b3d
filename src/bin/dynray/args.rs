//! Parsing and validation of argument values (before any work is done).

use anyhow::{bail, Context, Result};

/// `WxH`, each 1..=16384.
pub fn parse_size(s: &str) -> Result<(u32, u32)> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .with_context(|| format!("--size `{s}`: expected WIDTHxHEIGHT, e.g. 1024x1024"))?;
    let w: u32 = w
        .trim()
        .parse()
        .with_context(|| format!("--size `{s}`: width `{w}` is not a whole number"))?;
    let h: u32 = h
        .trim()
        .parse()
        .with_context(|| format!("--size `{s}`: height `{h}` is not a whole number"))?;
    if !(1..=16384).contains(&w) || !(1..=16384).contains(&h) {
        bail!("--size `{s}`: each side must be within 1..=16384");
    }
    Ok((w, h))
}

/// `A..B` (B excluded), `A..=B` (B included) or a single frame `A`.
pub fn parse_frames(s: &str) -> Result<std::ops::Range<u32>> {
    let num = |x: &str| -> Result<u32> {
        x.trim()
            .parse()
            .with_context(|| format!("--frames `{s}`: `{x}` is not a frame number"))
    };
    let r = if let Some((a, b)) = s.split_once("..=") {
        let (a, b) = (num(a)?, num(b)?);
        if b < a {
            bail!("--frames `{s}`: the range is reversed ({a} > {b})");
        }
        a..b.checked_add(1)
            .with_context(|| format!("--frames `{s}`: frame {b} is beyond the last frame number"))?
    } else if let Some((a, b)) = s.split_once("..") {
        let (a, b) = (num(a)?, num(b)?);
        if b < a {
            bail!("--frames `{s}`: the range is reversed ({a} > {b})");
        }
        if a == b {
            bail!("--frames `{s}`: the range is empty (use {a}..={a} for one frame)");
        }
        a..b
    } else {
        let a = num(s)?;
        a..a.checked_add(1)
            .with_context(|| format!("--frames `{s}`: frame {a} is beyond the last frame number"))?
    };
    if r.end - r.start > 1_000_000 {
        bail!("--frames `{s}`: more than 1,000,000 frames");
    }
    Ok(r)
}

/// `K/N` with `K < N`.
pub fn parse_shard(s: &str) -> Result<(u32, u32)> {
    let (k, n) = s
        .split_once('/')
        .with_context(|| format!("--shard `{s}`: expected K/N, e.g. 0/4"))?;
    let k: u32 = k
        .trim()
        .parse()
        .with_context(|| format!("--shard `{s}`: bad K"))?;
    let n: u32 = n
        .trim()
        .parse()
        .with_context(|| format!("--shard `{s}`: bad N"))?;
    if n == 0 || k >= n {
        bail!("--shard `{s}`: need 0 <= K < N");
    }
    Ok((k, n))
}

/// Replaces the last run of `#` in `pattern` with the zero-padded frame number.
pub fn frame_path(pattern: &str, frame: u32) -> String {
    let Some(end) = pattern.rfind('#') else {
        return pattern.to_string();
    };
    let start = pattern[..end].rfind(|c| c != '#').map_or(0, |i| i + 1);
    let width = end + 1 - start;
    format!(
        "{}{:0width$}{}",
        &pattern[..start],
        frame,
        &pattern[end + 1..],
        width = width
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes() {
        assert_eq!(parse_size("64x32").unwrap(), (64, 32));
        assert!(parse_size("0x32").is_err());
        assert!(parse_size("64").is_err());
        assert!(parse_size("ax2").is_err());
    }

    #[test]
    fn frames() {
        assert_eq!(parse_frames("0..3").unwrap(), 0..3);
        assert_eq!(parse_frames("2..=4").unwrap(), 2..5);
        assert_eq!(parse_frames("7").unwrap(), 7..8);
        assert!(parse_frames("5..2").is_err());
        assert!(parse_frames("3..3").is_err());
        assert!(parse_frames("4294967295").is_err());
        assert!(parse_frames("0..=4294967295").is_err());
    }

    #[test]
    fn paths() {
        assert_eq!(frame_path("out/f_####.exr", 7), "out/f_0007.exr");
        assert_eq!(frame_path("a#b##.exr", 3), "a#b03.exr");
        assert_eq!(frame_path("x.exr", 3), "x.exr");
    }
}
