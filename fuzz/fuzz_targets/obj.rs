//! Fuzzes the OBJ parser: any bytes must parse or give an error, never panic.
#![no_main]

use dynray::io::obj;
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    if let Ok(g) = obj::parse(Path::new("fuzz.obj"), data) {
        let n = g.positions.len();
        assert!(g.triangles.iter().flatten().all(|&v| (v as usize) < n));
    }
});
