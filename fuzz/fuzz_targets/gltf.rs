//! Fuzzes the glTF / GLB loader: any bytes must load or give an error, never panic (libFuzzer's
//! panic hook aborts, so the loader's last-resort `catch_unwind` does not hide panics here).
#![no_main]

use dynray::io::{gltf, LoadOptions};
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    // A folder that does not exist: external buffers fail to read instead of touching files.
    let path = Path::new("/nonexistent-dynray-fuzz/scene.gltf");
    if let Ok(l) = gltf::load_bytes(path, data, &LoadOptions::default()) {
        let mut f = l.scene.frame();
        for t in [0.0, 0.37, 1.0] {
            l.scene.evaluate(l.scene.time_range().1 * t, &mut f);
        }
        let _ = f.bounds();
    }
});
