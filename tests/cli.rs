//! The `dynray` command line: renders complete EXR files, validates arguments before any work,
//! and reports bad input with a non-zero exit and a clear message.

use std::path::Path;
use std::process::Command;

fn dynray(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_dynray"))
        .args(args)
        .output()
        .expect("run dynray")
}

/// Runs `dynray` and asserts it succeeded, showing `what` and its stderr otherwise.
fn dynray_ok(args: &[&str], what: &str) -> std::process::Output {
    let out = dynray(args);
    assert!(
        out.status.success(),
        "{what}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn files(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .map(|r| {
            r.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

#[test]
fn renders_three_complete_frames_of_the_default_scene() {
    let dir = tempfile::tempdir().unwrap();
    let pattern = dir.path().join("f_####.exr");
    dynray_ok(
        &[
            "render",
            "--frames",
            "0..3",
            "--size",
            "40x24",
            "--aov",
            "all",
            "--png",
            "--out",
            pattern.to_str().unwrap(),
        ],
        "render",
    );
    assert_eq!(
        files(dir.path()),
        [
            "f_0000.exr",
            "f_0000.png",
            "f_0001.exr",
            "f_0001.png",
            "f_0002.exr",
            "f_0002.png"
        ]
    );
    for f in 0..3 {
        let path = dir.path().join(format!("f_{f:04}.exr"));
        let image = exr::prelude::read_all_flat_layers_from_file(&path).expect("read back");
        let layer = &image.layer_data[0];
        assert_eq!(layer.size.width(), 40);
        assert_eq!(layer.size.height(), 24);
        let names: Vec<String> = layer
            .channel_data
            .list
            .iter()
            .map(|c| c.name.to_string())
            .collect();
        for n in [
            "R", "G", "B", "A", "Z", "N.X", "N.Y", "N.Z", "tri_id", "mesh_id",
        ] {
            assert!(names.iter().any(|x| x == n), "{n} missing in {names:?}");
        }
        let z = layer
            .channel_data
            .list
            .iter()
            .find(|c| c.name.to_string() == "Z")
            .unwrap();
        let zs: Vec<f32> = z.sample_data.values_as_f32().collect();
        assert_eq!(zs.len(), 40 * 24);
        assert!(zs.iter().any(|z| z.is_finite()), "no hit in frame {f}");
        let ids = layer
            .channel_data
            .list
            .iter()
            .find(|c| c.name.to_string() == "tri_id")
            .unwrap();
        assert!(matches!(ids.sample_data, exr::prelude::FlatSamples::U32(_)));
    }
    // A rerun of the same job skips complete frames.
    let again = dynray(&[
        "render",
        "--frames",
        "0..3",
        "--size",
        "40x24",
        "--aov",
        "all",
        "--png",
        "--out",
        pattern.to_str().unwrap(),
    ]);
    assert!(again.status.success());
    assert!(
        String::from_utf8_lossy(&again.stderr).contains("0 frame(s) written, 3 already complete")
    );
}

fn assert_fails(args: &[&str], needle: &str, dir: &Path) {
    let out = dynray(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} succeeded");
    assert!(
        err.contains(needle),
        "{args:?}: stderr `{err}` lacks `{needle}`"
    );
    assert!(files(dir).is_empty(), "{args:?} wrote {:?}", files(dir));
}

#[test]
fn bad_arguments_fail_clearly_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("f_####.exr");
    let out = out.to_str().unwrap();
    assert_fails(
        &["render", "--size", "64", "--out", out],
        "--size `64`",
        dir.path(),
    );
    assert_fails(
        &["render", "--size", "0x10", "--out", out],
        "--size `0x10`",
        dir.path(),
    );
    assert_fails(
        &["render", "--frames", "5..2", "--out", out],
        "reversed",
        dir.path(),
    );
    assert_fails(
        &["render", "--frames", "x..2", "--out", out],
        "--frames",
        dir.path(),
    );
    assert_fails(
        &["render", "/nonexistent/scene.gltf", "--out", out],
        "/nonexistent/scene.gltf",
        dir.path(),
    );
    assert_fails(
        &["render", "--accel", "bogus", "--out", out],
        "bogus",
        dir.path(),
    );
    assert_fails(
        &["render", "--aov", "colour", "--out", out],
        "--aov",
        dir.path(),
    );
    assert_fails(
        &["render", "--threads", "0", "--out", out],
        "--threads",
        dir.path(),
    );
    assert_fails(
        &["render", "--compression", "lzw", "--out", out],
        "--compression",
        dir.path(),
    );
    let single = dir.path().join("one.exr");
    assert_fails(
        &[
            "render",
            "--frames",
            "0..2",
            "--out",
            single.to_str().unwrap(),
        ],
        "#",
        dir.path(),
    );
}

/// Every `--compression` writes a file that reads back to the same samples (all are lossless).
#[test]
fn every_compression_reads_back_the_same_samples() {
    let dir = tempfile::tempdir().unwrap();
    let mut first: Option<Vec<(String, Vec<f32>)>> = None;
    for c in ["rle", "zip", "piz", "none"] {
        let path = dir.path().join(format!("{c}.exr"));
        dynray_ok(
            &[
                "render",
                "--frames",
                "2",
                "--size",
                "48x40",
                "--aov",
                "color,z,normal",
                "--compression",
                c,
                "--out",
                path.to_str().unwrap(),
            ],
            c,
        );
        let image = exr::prelude::read_all_flat_layers_from_file(&path).expect("read back");
        let samples: Vec<(String, Vec<f32>)> = image.layer_data[0]
            .channel_data
            .list
            .iter()
            .map(|ch| {
                (
                    ch.name.to_string(),
                    ch.sample_data.values_as_f32().collect(),
                )
            })
            .collect();
        assert_eq!(samples.len(), 8, "{c}: channels");
        match &first {
            None => first = Some(samples),
            Some(f) => {
                for ((na, a), (nb, b)) in f.iter().zip(&samples) {
                    assert_eq!(na, nb);
                    let same = a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
                    assert!(same, "{c}: channel {na} differs from rle");
                }
            }
        }
    }
}

#[test]
fn shards_split_the_frames() {
    let dir = tempfile::tempdir().unwrap();
    let pattern = dir.path().join("f_##.exr");
    for k in 0..2 {
        let shard = format!("{k}/2");
        dynray_ok(
            &[
                "render",
                "wave",
                "--triangles",
                "500",
                "--frames",
                "0..5",
                "--size",
                "16x16",
                "--shard",
                &shard,
                "--out",
                pattern.to_str().unwrap(),
            ],
            &shard,
        );
    }
    assert_eq!(
        files(dir.path()),
        ["f_00.exr", "f_01.exr", "f_02.exr", "f_03.exr", "f_04.exr"]
    );
}
