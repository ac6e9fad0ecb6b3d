//! Tight automatic framing (`dynray::fit_camera`): the fitted camera sees every vertex of
//! the frames it was fitted to, fills far more of the image than the loader's bounding-sphere
//! framing on real characters, and is scale-free (a tiny or a huge copy of a scene is framed the
//! same way).

mod common;

use dynray::io::LoadOptions;
use dynray::{fit_camera, Fit, Frame, Scene, FIT_MARGIN};
use glam::Vec3A;
use std::path::Path;

fn asset(rel: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/assets")
        .join(rel)
}

/// Share of the `n × n` camera rays that hit something (reference hits).
fn hit_fraction(scene: &Scene, frame: &Frame, n: u32) -> f64 {
    let cam = scene.camera().at(frame.time());
    let rays = common::camera_rays(&cam, n, n);
    let hits = common::reference_hits(frame, &rays);
    hits.iter().filter(|h| h.is_some()).count() as f64 / hits.len() as f64
}

/// Largest |NDC| coordinate of any finite vertex of `frame` under the scene's camera.
fn max_ndc(scene: &Scene, frame: &Frame, aspect: f32) -> f32 {
    let cam = scene.camera().at(frame.time());
    let f = (cam.target - cam.eye).normalize();
    let r = f.cross(cam.up).normalize();
    let u = r.cross(f);
    let th = (cam.vfov_deg.to_radians() * 0.5).tan();
    frame
        .positions()
        .iter()
        .filter(|p| p.is_finite())
        .map(|&p| {
            let d = p - cam.eye;
            let z = d.dot(f);
            assert!(z > 0.0, "a vertex is behind the fitted camera");
            (d.dot(r) / (z * th * aspect))
                .abs()
                .max((d.dot(u) / (z * th)).abs())
        })
        .fold(0.0, f32::max)
}

#[test]
fn fitted_camera_fills_the_image_on_real_characters() {
    // (file, least gain over the loader's framing, least hit fraction after the fit): a walking
    // man is tall and thin, so even a tight fit of a square image hits few pixels.
    for (file, min_gain, min_after) in [
        ("khronos_Fox/Fox.glb", 2.0, 0.3),
        ("khronos_CesiumMan/CesiumMan.glb", 1.5, 0.12),
        ("threejs_RobotExpressive/RobotExpressive.glb", 1.5, 0.2),
    ] {
        let path = asset(file);
        let mut scene = dynray::io::load_scene(&path, &LoadOptions::default()).unwrap();
        let frames: Vec<u32> = (0..scene.frame_count().min(8)).collect();
        let mut frame = scene.frame();
        scene.evaluate(scene.frame_time(0), &mut frame);
        let before = hit_fraction(&scene, &frame, 64);
        scene.set_camera(fit_camera(&scene, &frames, 64, 64, Fit::Clip));
        let after = hit_fraction(&scene, &frame, 64);
        eprintln!("{file}: hit fraction {before:.3} -> {after:.3}");
        assert!(
            after >= min_gain * before && after > min_after,
            "{file}: hit fraction {before:.3} -> {after:.3}"
        );
        // Every vertex of every fitted frame is inside the image, inside the margin.
        for &f in &frames {
            scene.evaluate(scene.frame_time(f), &mut frame);
            let m = max_ndc(&scene, &frame, 1.0);
            assert!(m <= 1.0 - FIT_MARGIN + 1e-3, "{file} frame {f}: ndc {m}");
        }
    }
}

#[test]
fn per_frame_fit_follows_the_geometry() {
    let mut scene = dynray::io::load_scene(
        asset("khronos_CesiumMilkTruck/CesiumMilkTruck.glb"),
        &LoadOptions::default(),
    )
    .unwrap();
    let frames = [0u32, 10, 20, 30];
    scene.set_camera(fit_camera(&scene, &frames, 96, 48, Fit::Frame));
    let mut frame = scene.frame();
    for &f in &frames {
        scene.evaluate(scene.frame_time(f), &mut frame);
        let m = max_ndc(&scene, &frame, 2.0);
        // Tight on this frame: the outermost vertex touches the margin.
        assert!((m - (1.0 - FIT_MARGIN)).abs() < 2e-3, "frame {f}: ndc {m}");
    }
}

/// The same scene scaled by 1e-4 and by 1e4 (about its own origin) gives the same image: the fit
/// does not clamp small scenes to a minimum size.
#[test]
fn fit_is_scale_free() {
    use dynray::{CameraTrack, Mesh, StaticPositions};
    use std::sync::Arc;
    let base = dynray::procedural::Procedural::Twister
        .build(2_000, 3)
        .unwrap();
    let f0 = base.frame();
    let mut fractions = Vec::new();
    for scale in [1e-4f32, 1.0, 1e4] {
        let pos: Vec<Vec3A> = f0.positions().iter().map(|&p| p * scale).collect();
        let meshes = vec![Mesh {
            name: "m".into(),
            color: [1.0; 3],
            tris: 0..f0.triangles().len() as u32,
            verts: 0..pos.len() as u32,
        }];
        let mut s = Scene::new(
            "scaled",
            meshes,
            f0.triangles().to_vec(),
            Arc::new(StaticPositions(pos)),
            CameraTrack::Fixed(base.camera().at(0.0)),
            (0.0, 0.0),
            30.0,
        )
        .unwrap();
        s.set_camera(fit_camera(&s, &[0], 48, 48, Fit::Clip));
        let fr = s.frame();
        fractions.push(hit_fraction(&s, &fr, 48));
    }
    assert!(fractions[1] > 0.2, "{fractions:?}");
    for f in &fractions {
        assert!((f - fractions[1]).abs() < 0.02, "{fractions:?}");
    }
}
