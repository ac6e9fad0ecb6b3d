//! The memory budget: one process-wide limit in bytes that every structure and the film compare
//! their estimated size with **before** they allocate, failing with [`Error::MemoryBudget`]
//! (what was estimated, for what, and the budget) instead of being killed by the system.
//!
//! The default is [`DEFAULT_FRACTION`] of the machine's RAM (`MemTotal` of `/proc/meminfo`),
//! or [`FALLBACK_BYTES`] where that cannot be read; `dynray --max-memory` and
//! [`set_max_memory`] change it.

use crate::error::{Error, Result};
use std::sync::atomic::{AtomicU64, Ordering};

/// Share of the machine's RAM the default budget allows.
pub const DEFAULT_FRACTION: f64 = 0.75;
/// Budget when the machine's RAM cannot be read: 4 GiB.
pub const FALLBACK_BYTES: u64 = 4 << 30;

/// 0: not set, the default applies.
static MAX_MEMORY: AtomicU64 = AtomicU64::new(0);

/// The machine's RAM in bytes (`MemTotal` of `/proc/meminfo`), if readable.
pub fn system_memory() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = s.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    kb.checked_mul(1024)
}

/// The default budget: [`DEFAULT_FRACTION`] of [`system_memory`], else [`FALLBACK_BYTES`].
pub fn default_max_memory() -> u64 {
    system_memory().map_or(FALLBACK_BYTES, |m| (m as f64 * DEFAULT_FRACTION) as u64)
}

/// Sets the budget for the whole process (`0` restores the default).
pub fn set_max_memory(bytes: u64) {
    MAX_MEMORY.store(bytes, Ordering::Relaxed);
}

/// The budget in force, in bytes.
pub fn max_memory() -> u64 {
    match MAX_MEMORY.load(Ordering::Relaxed) {
        0 => default_max_memory(),
        b => b,
    }
}

/// `Ok` when an allocation of `bytes` for `what` fits the budget.
pub fn check(what: impl FnOnce() -> String, bytes: u64) -> Result<()> {
    let budget = max_memory();
    if bytes > budget {
        return Err(Error::MemoryBudget {
            what: what(),
            bytes,
            budget,
        });
    }
    Ok(())
}

/// `bytes` in GiB/MiB/KiB for messages.
pub fn human(bytes: u64) -> String {
    let b = bytes as f64;
    if b >= (1u64 << 30) as f64 {
        format!("{:.1} GiB", b / (1u64 << 30) as f64)
    } else if b >= (1u64 << 20) as f64 {
        format!("{:.1} MiB", b / (1u64 << 20) as f64)
    } else {
        format!("{:.1} KiB", b / 1024.0)
    }
}

/// Parses a size: a number of bytes with an optional suffix `K`, `M`, `G`, `T` (powers of
/// 1024, an optional `B` or `iB` after it), e.g. `512M`, `8G`, `1.5GiB`.
pub fn parse_bytes(s: &str) -> Option<u64> {
    let t = s.trim();
    let t = t
        .strip_suffix("iB")
        .or_else(|| t.strip_suffix('B'))
        .unwrap_or(t);
    let (num, mul) = match t.chars().last()? {
        'k' | 'K' => (&t[..t.len() - 1], 1u64 << 10),
        'm' | 'M' => (&t[..t.len() - 1], 1 << 20),
        'g' | 'G' => (&t[..t.len() - 1], 1 << 30),
        't' | 'T' => (&t[..t.len() - 1], 1 << 40),
        _ => (t, 1),
    };
    let v: f64 = num.trim().parse().ok()?;
    let b = v * mul as f64;
    (b.is_finite() && b >= 1.0 && b < u64::MAX as f64).then_some(b as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_with_binary_suffixes() {
        assert_eq!(parse_bytes("512M"), Some(512 << 20));
        assert_eq!(parse_bytes("8G"), Some(8 << 30));
        assert_eq!(parse_bytes("1.5GiB"), Some(3 << 29));
        assert_eq!(parse_bytes("1000"), Some(1000));
        assert_eq!(parse_bytes("0"), None);
        assert_eq!(parse_bytes("-1G"), None);
        assert_eq!(parse_bytes("lots"), None);
    }

    #[test]
    fn the_default_is_a_fraction_of_the_ram() {
        let d = default_max_memory();
        match system_memory() {
            Some(m) => assert!(d < m && d as f64 >= m as f64 * 0.7),
            None => assert_eq!(d, FALLBACK_BYTES),
        }
    }
}
