//! `dynray export`: posed triangles in dynray's order, round-trip floats, checked against the
//! exact animation.

use std::path::Path;
use std::process::Command;

fn assets() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/assets")
}

fn export(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_dynray"))
        .arg("export")
        .args(args)
        .output()
        .expect("running dynray")
}

fn vertices(text: &str) -> Vec<[f64; 3]> {
    text.lines()
        .filter_map(|l| l.strip_prefix("v "))
        .map(|l| {
            let v: Vec<f64> = l
                .split_whitespace()
                .map(|x| x.parse().expect("float"))
                .collect();
            [v[0], v[1], v[2]]
        })
        .collect()
}

/// AnimatedTriangle rotates about Z through keys 0°, 90°, 180°, 270°, 360° at 0, 0.25, …, 1 s:
/// at t = 0.37 s (frame 37 at 100 fps) the slerp gives exactly 90° + 0.48 · 90° = 133.2°.
#[test]
fn animated_triangle_at_0_37_s_is_the_exact_rotation() {
    let gltf = assets().join("khronos_AnimatedTriangle/AnimatedTriangle.gltf");
    if !gltf.exists() {
        eprintln!("skipped: {} not present", gltf.display());
        return;
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("posed_####.obj");
    let o = export(&[
        gltf.to_str().expect("path"),
        "--fps",
        "100",
        "--frames",
        "36..=38",
        "--out",
        out.to_str().expect("path"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(dir.path().join("posed_0037.obj")).expect("frame 37");
    let v = vertices(&text);
    assert_eq!(v.len(), 3, "{text}");
    assert!(text.contains("\nf 1 2 3\n"), "{text}");
    let a = 133.2f64.to_radians();
    let rest = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    for (got, r) in v.iter().zip(rest) {
        let want = [
            a.cos() * r[0] - a.sin() * r[1],
            a.sin() * r[0] + a.cos() * r[1],
            r[2],
        ];
        for k in 0..3 {
            assert!((got[k] - want[k]).abs() < 1e-6, "{got:?} vs {want:?}");
        }
    }
    for f in ["posed_0036.obj", "posed_0038.obj"] {
        assert!(dir.path().join(f).exists(), "{f}");
    }
}

/// The export reads back through dynray's OBJ loader to the same triangles, bit for bit.
#[test]
fn an_exported_frame_reads_back_bit_for_bit_in_the_same_order() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("w.obj");
    let o = export(&[
        "wave",
        "--triangles",
        "500",
        "--frames",
        "3",
        "--out",
        out.to_str().expect("path"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let scene = dynray::procedural::Procedural::Wave
        .build(500, 1)
        .expect("wave");
    let mut frame = scene.frame();
    scene.evaluate(scene.frame_time(3), &mut frame);
    let back = dynray::io::load(&out, &Default::default())
        .expect("read back")
        .scene;
    let mut f2 = back.frame();
    back.evaluate(0.0, &mut f2);
    assert_eq!(frame.len(), f2.len());
    for i in 0..frame.len() as u32 {
        assert_eq!(frame.tri(i), f2.tri(i), "triangle {i}");
    }
}

#[test]
fn export_refuses_a_bad_pattern_with_one_line() {
    let o = export(&["wave", "--frames", "0..3", "--out", "x.obj"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--out") && err.lines().count() == 1, "{err}");
}
