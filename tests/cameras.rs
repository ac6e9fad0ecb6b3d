//! Cameras: `--camera eye=..,target=..[,up=..][,fov=..]` parsed and checked, `--camera-node`
//! by name or index (the file's first camera node is the scene's default camera), and the
//! conflicts with `--fit`.

use dynray::Camera;
use glam::Vec3A;
use std::path::Path;
use std::process::Command;

fn dynray(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_dynray"))
        .args(args)
        .output()
        .expect("run dynray")
}

/// The spec's keys in any order, its defaults, and every malformed spec refused by name.
#[test]
fn camera_specs_parse_and_bad_ones_are_refused() {
    let c = Camera::parse("eye=1,2,3,target=0,0,0").unwrap();
    assert_eq!(
        (c.eye, c.target, c.up, c.vfov_deg),
        (Vec3A::new(1.0, 2.0, 3.0), Vec3A::ZERO, Vec3A::Y, 40.0)
    );
    let c = Camera::parse("fov=25, target=0,1,0, up=0,0,1, eye=5,0,0").unwrap();
    assert_eq!((c.up, c.vfov_deg, c.target), (Vec3A::Z, 25.0, Vec3A::Y));
    for (bad, says) in [
        ("eye=1,2,3", "required"),
        ("eye=1,2,target=0,0,0", "not a finite number"),
        ("eye=0,0,0,target=0,0,0", "same point"),
        ("eye=0,0,1,target=0,0,0,up=0,0,2", "parallel"),
        ("eye=0,0,1,target=0,0,0,fov=180", "outside"),
        ("eye=0,0,1,target=0,0,0,zoom=2", "unknown key"),
        ("eye=0,0,inf,target=0,0,0", "finite"),
        ("eye=0,0,1,target=0,0", "three numbers"),
    ] {
        let e = Camera::parse(bad).unwrap_err().to_string();
        assert!(e.contains(says), "{bad}: {e}");
    }
}

/// `--camera-node` by name and by index gives the default render of a file whose first camera
/// it is; `--camera` gives another image; unknown nodes and `--fit` together with a camera are
/// refused with a reason.
#[test]
fn camera_node_and_camera_flags_render() {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/assets/bevy_animated_camera_and_light/animated_camera_and_light.glb");
    if !scene.exists() {
        eprintln!("skipped: {} missing", scene.display());
        return;
    }
    let s = scene.to_str().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let render = |name: &str, extra: &[&str]| {
        let out = dir.path().join(format!("{name}_####.exr"));
        let mut args = vec![
            "render",
            s,
            "--frames",
            "0",
            "--size",
            "48x48",
            "--png",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let o = dynray(&args);
        assert!(
            o.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        std::fs::read(dir.path().join(format!("{name}_0000.png"))).unwrap()
    };
    let info = dynray(&["info", s]);
    let text = String::from_utf8_lossy(&info.stdout);
    let line = text
        .lines()
        .find(|l| l.starts_with("cameras"))
        .unwrap_or_else(|| panic!("no cameras line in\n{text}"));
    let index = line.split_whitespace().nth(1).unwrap().to_string();
    let default = render("default", &[]);
    assert_eq!(render("byname", &["--camera-node", "CameraNode"]), default);
    assert_eq!(render("byindex", &["--camera-node", &index]), default);
    let other = render("eye", &["--camera", "eye=0,12,0.01,target=0,0,0,fov=60"]);
    assert_ne!(other, default);
    for (args, says) in [
        (vec!["--camera-node", "nope"], "no camera node"),
        (
            vec!["--camera", "eye=0,1,2,target=0,0,0", "--fit", "clip"],
            "cannot be used",
        ),
        (
            vec!["--camera-node", "CameraNode", "--fit", "clip"],
            "cannot be used",
        ),
    ] {
        let mut a = vec!["render", s, "--frames", "0", "--size", "8x8"];
        a.extend_from_slice(&args);
        a.extend_from_slice(&["--out", "/nonexistent/x_#.exr"]);
        let o = dynray(&a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(says), "{args:?}: {err}");
    }
}
