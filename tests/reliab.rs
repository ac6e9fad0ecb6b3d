//! Reliability of the command line (issue 16): resumes trust only complete frames, temporary
//! files cannot collide and do not outlive dead runs, scheduler variables shard correctly, the
//! memory budget and the frame, thread and coordinate limits stop bad runs before any work, and
//! output to a closed pipe ends quietly.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn cmd(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_dynray"));
    c.args(args);
    for v in [
        "SLURM_ARRAY_TASK_ID",
        "SLURM_ARRAY_TASK_MIN",
        "SLURM_ARRAY_TASK_MAX",
        "SLURM_ARRAY_TASK_STEP",
        "SLURM_ARRAY_TASK_COUNT",
        "JOB_COMPLETION_INDEX",
        "DYNRAY_SHARDS",
    ] {
        c.env_remove(v);
    }
    c
}

fn run(c: &mut Command) -> (bool, String) {
    let out = c.output().expect("run dynray");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn ok(args: &[&str]) -> String {
    let (good, err) = run(&mut cmd(args));
    assert!(good, "dynray {args:?}: {err}");
    err
}

fn fails(args: &[&str], needle: &str) {
    let (good, err) = run(&mut cmd(args));
    assert!(!good, "dynray {args:?} should fail");
    assert!(
        err.contains(needle),
        "dynray {args:?}: `{needle}` not in: {err}"
    );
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

fn render_args<'a>(pattern: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut a = vec![
        "render", "--frames", "0..4", "--size", "24x16", "--out", pattern,
    ];
    a.extend_from_slice(extra);
    a
}

fn written(stderr: &str) -> usize {
    let s = stderr
        .lines()
        .find(|l| l.contains("frame(s) written"))
        .unwrap_or_else(|| panic!("no summary in {stderr}"));
    s.trim_start_matches("dynray: ")
        .split_whitespace()
        .next()
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("bad summary {s}"))
}

#[test]
fn resume_rerenders_every_incomplete_frame() {
    let dir = tempfile::tempdir().unwrap();
    let pattern = dir.path().join("f_####.exr");
    let p = pattern.to_str().unwrap();
    assert_eq!(written(&ok(&render_args(p, &[]))), 4);
    let reference: Vec<Vec<u8>> = (0..4)
        .map(|f| std::fs::read(dir.path().join(format!("f_{f:04}.exr"))).unwrap())
        .collect();
    let frame = |f: usize| dir.path().join(format!("f_{f:04}.exr"));
    // 0 bytes, truncated, one flipped byte in the pixel data, and a directory of that name.
    std::fs::write(frame(0), b"").unwrap();
    std::fs::write(frame(1), &reference[1][..reference[1].len() / 2]).unwrap();
    let mut bad = reference[2].clone();
    let last = bad.len() - 3;
    bad[last] ^= 0x55;
    std::fs::write(frame(2), &bad).unwrap();
    std::fs::remove_file(frame(3)).unwrap();
    std::fs::create_dir(frame(3)).unwrap();
    // The directory cannot be replaced: a clear error, never "already complete".
    let (good, err) = run(&mut cmd(&render_args(p, &[])));
    assert!(!good, "a directory in a frame's place must fail: {err}");
    assert!(err.contains("f_0003.exr"), "{err}");
    // Frames 0..=2 were redone before frame 3 failed.
    std::fs::remove_dir(frame(3)).unwrap();
    let err = ok(&render_args(p, &[]));
    assert_eq!(written(&err), 1, "{err}");
    for (f, want) in reference.iter().enumerate() {
        assert_eq!(&std::fs::read(frame(f)).unwrap(), want, "frame {f}");
    }
    // Complete frames of another size or other channels are not this job's.
    assert_eq!(written(&ok(&render_args(p, &[]))), 0);
    let mut other = render_args(p, &[]);
    other[4] = "16x16";
    assert_eq!(written(&ok(&other)), 4);
    assert_eq!(written(&ok(&render_args(p, &["--aov", "color"]))), 4);
    assert_eq!(written(&ok(&render_args(p, &["--aov", "color"]))), 0);
}

#[test]
fn a_missing_or_broken_png_makes_its_frame_incomplete() {
    let dir = tempfile::tempdir().unwrap();
    let pattern = dir.path().join("f_####.exr");
    let p = pattern.to_str().unwrap();
    assert_eq!(written(&ok(&render_args(p, &["--png"]))), 4);
    std::fs::remove_file(dir.path().join("f_0001.png")).unwrap();
    std::fs::write(dir.path().join("f_0002.png"), b"\x89PNG").unwrap();
    assert_eq!(written(&ok(&render_args(p, &["--png"]))), 2);
    assert_eq!(written(&ok(&render_args(p, &["--png"]))), 0);
}

#[test]
fn png_without_colour_fails_before_any_frame() {
    let dir = tempfile::tempdir().unwrap();
    let pattern = dir.path().join("f_####.exr");
    let p = pattern.to_str().unwrap();
    fails(
        &render_args(p, &["--aov", "z", "--png"]),
        "--png needs the color",
    );
    assert!(files(dir.path()).is_empty());
}

#[test]
fn stale_temporary_files_of_dead_runs_are_removed() {
    let dir = tempfile::tempdir().unwrap();
    let pattern = dir.path().join("f_####.exr");
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .unwrap_or_default()
        .trim()
        .chars()
        .filter(|c| c.is_ascii_alphanumeric() || *c == '.')
        .collect::<String>();
    if host.is_empty() {
        return;
    }
    // PIDs above the kernel's limit (at most 2^22) are never alive.
    let dead = dir
        .path()
        .join(format!(".f_0001.exr.tmp-{host}-999999999-00ff00ff00ff00ff"));
    let alive = dir.path().join(format!(
        ".f_0002.exr.tmp-{host}-{}-00ff00ff00ff00ff",
        std::process::id()
    ));
    let unrelated = dir.path().join(".notes.tmp-x");
    for f in [&dead, &alive, &unrelated] {
        std::fs::write(f, b"partial").unwrap();
    }
    ok(&render_args(pattern.to_str().unwrap(), &[]));
    assert!(!dead.exists(), "the dead run's temp file stays");
    assert!(alive.exists(), "a live process's temp file was removed");
    assert!(unrelated.exists());
}

#[test]
fn temporary_names_differ_per_call_and_name_host_and_pid() {
    let p = Path::new("out/frame_0001.exr");
    let (a, b) = (dynray::io::temp_path(p), dynray::io::temp_path(p));
    assert_ne!(a, b, "two writers of one frame must not share a temp file");
    let name = a.file_name().unwrap().to_string_lossy().into_owned();
    assert!(name.starts_with(".frame_0001.exr.tmp-"), "{name}");
    assert!(
        name.contains(&format!("-{}-", std::process::id())),
        "{name}"
    );
}

/// Frames rendered by each task of a scheduler array, by its environment.
fn shard_frames(envs: &[(&str, String)], dir: &Path) -> Result<Vec<u32>, String> {
    let pattern = dir.join("f_####.exr");
    let before = files(dir);
    let mut c = cmd(&[
        "render",
        "--frames",
        "0..9",
        "--size",
        "8x8",
        "--out",
        pattern.to_str().unwrap(),
    ]);
    for (k, v) in envs {
        c.env(k, v);
    }
    let (good, err) = run(&mut c);
    if !good {
        return Err(err);
    }
    Ok(files(dir)
        .into_iter()
        .filter(|f| !before.contains(f))
        .map(|f| f[2..6].parse().unwrap())
        .collect())
}

#[test]
fn slurm_arrays_of_any_start_and_step_cover_every_frame_once() {
    for (min, max, step) in [(1u32, 3u32, 1u32), (0, 3, 1), (5, 17, 4), (2, 2, 1)] {
        let dir = tempfile::tempdir().unwrap();
        let mut all = Vec::new();
        let mut id = min;
        while id <= max {
            let count = (max - min) / step + 1;
            let env = vec![
                ("SLURM_ARRAY_TASK_ID", id.to_string()),
                ("SLURM_ARRAY_TASK_MIN", min.to_string()),
                ("SLURM_ARRAY_TASK_MAX", max.to_string()),
                ("SLURM_ARRAY_TASK_STEP", step.to_string()),
                ("SLURM_ARRAY_TASK_COUNT", count.to_string()),
            ];
            all.extend(shard_frames(&env, dir.path()).unwrap_or_else(|e| panic!("{id}: {e}")));
            id += step;
        }
        all.sort_unstable();
        assert_eq!(all, (0..9).collect::<Vec<_>>(), "array {min}-{max}:{step}");
    }
}

#[test]
fn an_irregular_slurm_list_and_a_k8s_index_without_count_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let env = vec![
        ("SLURM_ARRAY_TASK_ID", "4".to_string()),
        ("SLURM_ARRAY_TASK_MIN", "1".to_string()),
        ("SLURM_ARRAY_TASK_MAX", "9".to_string()),
        ("SLURM_ARRAY_TASK_COUNT", "3".to_string()),
    ];
    let e = shard_frames(&env, dir.path()).unwrap_err();
    assert!(e.contains("SLURM_ARRAY_TASK_COUNT is 3"), "{e}");
    let e = shard_frames(&[("JOB_COMPLETION_INDEX", "1".into())], dir.path()).unwrap_err();
    assert!(e.contains("DYNRAY_SHARDS"), "{e}");
    assert!(files(dir.path()).is_empty());
    let k8s = [
        ("JOB_COMPLETION_INDEX", "1".to_string()),
        ("DYNRAY_SHARDS", "3".to_string()),
    ];
    assert_eq!(shard_frames(&k8s, dir.path()).unwrap(), [1, 4, 7]);
}

#[test]
fn a_film_over_the_memory_budget_fails_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let pattern = dir.path().join("f_####.exr");
    let p = pattern.to_str().unwrap();
    fails(
        &[
            "render",
            "--frames",
            "0",
            "--size",
            "16384x16384",
            "--aov",
            "all",
            "--out",
            p,
        ],
        "memory budget",
    );
    fails(
        &[
            "render",
            "--frames",
            "0",
            "--size",
            "512x512",
            "--max-memory",
            "1M",
            "--out",
            p,
        ],
        "a 512x512 film",
    );
    fails(
        &[
            "render",
            "--frames",
            "0",
            "--max-memory",
            "lots",
            "--out",
            p,
        ],
        "--max-memory `lots`",
    );
    assert!(files(dir.path()).is_empty());
}

#[test]
fn huge_thread_counts_are_capped_and_the_last_frame_number_does_not_wrap() {
    let dir = tempfile::tempdir().unwrap();
    let pattern = dir.path().join("f_####.exr");
    let p = pattern.to_str().unwrap();
    let err = ok(&[
        "render",
        "--frames",
        "0",
        "--size",
        "8x8",
        "--threads",
        "100000",
        "--out",
        p,
    ]);
    assert!(err.contains("--threads 100000 capped to"), "{err}");
    fails(
        &[
            "render",
            "--frames",
            "4294967295",
            "--size",
            "8x8",
            "--out",
            p,
        ],
        "beyond the last frame number",
    );
}

fn obj_with(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn coordinates_past_the_f32_test_range_are_refused_and_below_it_render() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o_####.exr");
    let far = obj_with(
        dir.path(),
        "far.obj",
        "v 7e12 0 0\nv 7.1e12 0 0\nv 7e12 1e11 0\nf 1 2 3\n",
    );
    fails(
        &[
            "render",
            far.to_str().unwrap(),
            "--size",
            "8x8",
            "--out",
            out.to_str().unwrap(),
        ],
        "beyond the 1e12",
    );
    // At 1e11 the frame renders and the triangle covers the framed image's centre.
    let near = obj_with(
        dir.path(),
        "near.obj",
        "v 1e11 0 0\nv 1.2e11 0 0\nv 1e11 2e10 0\nf 1 2 3\n",
    );
    ok(&[
        "render",
        near.to_str().unwrap(),
        "--size",
        "8x8",
        "--aov",
        "tri",
        "--out",
        out.to_str().unwrap(),
    ]);
    let img = exr::prelude::read_all_flat_layers_from_file(dir.path().join("o_0000.exr")).unwrap();
    let ch = &img.layer_data[0].channel_data.list[0];
    let hits = (0..64)
        .filter(|&i| ch.sample_data.value_by_flat_index(i).to_u32() != u32::MAX)
        .count();
    assert!(hits > 0, "a scene at 1e11 rendered blank");
}

#[test]
fn output_to_a_closed_pipe_ends_quietly() {
    let mut child = cmd(&["info", "twister"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn coincident_triangles_keep_the_grid_linear_and_exact() {
    use dynray::Ray;
    use dynray::{Accel, AccelKind, AccelVisitor, Reference};
    use dynray::{Frame, Scene};
    use glam::Vec3A;
    let n = 3000u32;
    let pos = vec![Vec3A::ZERO, Vec3A::X, Vec3A::Y];
    let scene = Scene::from_triangles(pos, (0..n).map(|_| [0, 1, 2]).collect()).unwrap();
    let frame = scene.frame();
    let rays: Vec<Ray> = (0..64)
        .map(|i| {
            let (x, y) = ((i % 8) as f32 / 8.0 + 0.03, (i / 8) as f32 / 8.0 + 0.02);
            Ray::new(Vec3A::new(x, y, 1.0), Vec3A::new(0.01, -0.02, -1.0))
        })
        .collect();
    struct Check<'a>(&'a Frame, &'a [Ray], u32);
    impl AccelVisitor for Check<'_> {
        type Output = ();
        fn visit<A: Accel + 'static>(self, mut a: A) {
            let stats = a.update(self.0).unwrap();
            assert!(
                stats.refs <= 40 * self.2 as usize,
                "{}: {} references for {} coincident triangles",
                a.name(),
                stats.refs,
                self.2
            );
            let (mut s, mut rs) = (A::Scratch::default(), Default::default());
            for r in self.1 {
                let want = Reference.intersect(self.0, r, &mut rs).map(|h| h.tri);
                assert_eq!(a.intersect(self.0, r, &mut s).map(|h| h.tri), want, "{r:?}");
            }
        }
    }
    for kind in ["grid", "grid-cgt"] {
        AccelKind::parse(kind)
            .unwrap()
            .visit(&scene, Check(&frame, &rays, n))
            .unwrap();
    }
}

#[test]
fn tiny_scenes_fill_the_frame() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t_####.exr");
    let tiny = obj_with(
        dir.path(),
        "tiny.obj",
        "v 0 0 0\nv 2e-5 0 0\nv 0 2e-5 0\nv 2e-5 2e-5 0\nf 1 2 4\nf 1 4 3\n",
    );
    ok(&[
        "render",
        tiny.to_str().unwrap(),
        "--size",
        "16x16",
        "--aov",
        "tri",
        "--out",
        out.to_str().unwrap(),
    ]);
    let img = exr::prelude::read_all_flat_layers_from_file(dir.path().join("t_0000.exr")).unwrap();
    let ch = &img.layer_data[0].channel_data.list[0];
    let hits = (0..256)
        .filter(|&i| ch.sample_data.value_by_flat_index(i).to_u32() != u32::MAX)
        .count();
    assert!(hits > 32, "a 2e-5 square covers {hits} of 256 pixels");
}

#[test]
fn structures_over_the_memory_budget_fail_naming_the_scene_and_the_estimate() {
    let dir = tempfile::tempdir().unwrap();
    let pattern = dir.path().join("f_####.exr");
    let p = pattern.to_str().unwrap();
    for (accel, what) in [
        (
            "kdtree-frustum",
            "the kd-tree of 99400 triangles needs about",
        ),
        (
            "obvhs-rebuild",
            "the obvhs BVH of 99400 triangles needs about",
        ),
        (
            "spacetime",
            "the space-time kd-tree of 99400 triangles over",
        ),
    ] {
        let args = [
            "render",
            "twister",
            "--triangles",
            "100000",
            "--frames",
            "0",
            "--size",
            "32x32",
            "--accel",
            accel,
            "--max-memory",
            "4M",
            "--out",
            p,
        ];
        fails(&args, what);
        fails(&args, "twister: ");
        fails(&args, "memory budget is 4.0 MiB");
    }
    assert!(files(dir.path()).is_empty());
}
