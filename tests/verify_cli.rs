//! `dynray verify` and `dynray bench --check-rays all`: every ray of every frame is checked.

use std::process::Command;

fn dynray(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_dynray"))
        .args(args)
        .output()
        .expect("running dynray")
}

#[test]
fn verify_checks_every_ray_of_every_frame_and_refuses_too_much_work() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().to_str().expect("path");
    let o = dynray(&[
        "verify",
        "wave",
        "--triangles",
        "300",
        "--size",
        "16x12",
        "--frames",
        "0..3",
        "--structures",
        "grid-cgt,kdtree,brute-mt",
        "--out",
        out,
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{}\n{stdout}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(stdout.contains("576 rays"), "{stdout}");
    assert_eq!(stdout.matches("576 rays:").count(), 3, "{stdout}");
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("report.json")).expect("json"),
    )
    .expect("parse");
    assert_eq!(json["check_rays_per_frame"], 192);
    let o = dynray(&["verify", "wave", "--size", "64x64", "--max-work", "1000"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--max-work"));
}

#[test]
fn bench_check_rays_all_checks_every_pixel() {
    let dir = tempfile::tempdir().expect("tempdir");
    let o = dynray(&[
        "bench",
        "marbles",
        "--triangles",
        "400",
        "--size",
        "20x10",
        "--frames",
        "0..2",
        "--check-rays",
        "all",
        "--structures",
        "grid",
        "--out",
        dir.path().to_str().expect("path"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(dir.path().join("report.csv")).expect("csv");
    let row = csv.lines().nth(1).expect("row");
    assert_eq!(row.split(',').nth(8), Some("400"), "{row}");
    let o = dynray(&["bench", "--check-rays", "some"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--check-rays"));
}
