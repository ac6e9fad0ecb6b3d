//! Reference images: small renders (96×96, full mode: textures, the key light, hard shadows)
//! of Fox, CesiumMan, CesiumMilkTruck, RobotExpressive and composite_stage, made by this
//! project with `DYNRAY_BLESS=1 cargo test --release --test reference_images` and committed in
//! `tests/images/`. A fresh render must match them up to a few pixels (texture filtering is the
//! only tolerated source of difference, e.g. a different SIMD width in the bilinear weights).

use std::path::Path;
use std::process::Command;

const SCENES: [(&str, &str); 5] = [
    ("fox", "khronos_Fox/Fox.glb"),
    ("cesium_man", "khronos_CesiumMan/CesiumMan.glb"),
    ("milk_truck", "khronos_CesiumMilkTruck/CesiumMilkTruck.glb"),
    ("robot", "threejs_RobotExpressive/RobotExpressive.glb"),
    ("stage", "composite_stage/composite_stage.glb"),
];

/// Pixels allowed to differ by more than [`LEVELS`] 8-bit levels in some channel.
const PIXELS: usize = 8;
const LEVELS: i32 = 3;

fn rgba(png: &[u8]) -> image::RgbaImage {
    image::load_from_memory(png)
        .expect("decode PNG")
        .into_rgba8()
}

#[test]
fn fresh_renders_match_the_reference_images() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let assets = root.join("../shared/assets");
    let bless = std::env::var_os("DYNRAY_BLESS").is_some();
    let dir = tempfile::tempdir().unwrap();
    for (name, rel) in SCENES {
        let scene = assets.join(rel);
        if !scene.exists() {
            eprintln!("skipped {name}: {} missing", scene.display());
            continue;
        }
        let out = dir.path().join(format!("{name}_#.exr"));
        let o = Command::new(env!("CARGO_BIN_EXE_dynray"))
            .args(["render", scene.to_str().unwrap(), "--frames", "0"])
            .args(["--size", "96x96", "--png", "--aov", "color"])
            .args(["--out", out.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let fresh = std::fs::read(dir.path().join(format!("{name}_0.png"))).unwrap();
        let reference = root.join(format!("tests/images/{name}.png"));
        if bless {
            std::fs::write(&reference, &fresh).unwrap();
            continue;
        }
        let want = rgba(&std::fs::read(&reference).unwrap_or_else(|e| {
            panic!("{}: {e} (make it with DYNRAY_BLESS=1)", reference.display())
        }));
        let got = rgba(&fresh);
        assert_eq!(got.dimensions(), want.dimensions(), "{name}");
        let differ = got
            .pixels()
            .zip(want.pixels())
            .filter(|(a, b)| (0..4).any(|k| (i32::from(a[k]) - i32::from(b[k])).abs() > LEVELS))
            .count();
        assert!(
            differ <= PIXELS,
            "{name}: {differ} pixels differ from {}",
            reference.display()
        );
        // Not black, and shaded: the hit pixels span a range of brightness.
        let lum: Vec<u32> = got
            .pixels()
            .filter(|p| p[3] > 0)
            .map(|p| u32::from(p[0]) + u32::from(p[1]) + u32::from(p[2]))
            .collect();
        assert!(
            lum.len() > 96 * 96 / 20,
            "{name}: only {} hit pixels",
            lum.len()
        );
        let (lo, hi) = (lum.iter().min().unwrap(), lum.iter().max().unwrap());
        assert!(hi - lo > 200 && *hi > 300, "{name}: brightness {lo}..{hi}");
    }
}
