//! Criterion suite of the loaders: `load/<format>/<scene>`, `evaluate/<format>/<scene>` (one
//! animation evaluation into a reused frame) and, for scale, `frame/obvhs-rebuild/<scene>_1024`
//! (BVH rebuild plus a 1024² trace of the same frame), so evaluation can be read as a fraction
//! of a frame's trace time. The largest shared assets are used; the traced fixtures are first
//! checked against the f64 reference on a sample of rays.
//! Run: `DYNRAY_ASSETS=/path/to/shared/assets cargo bench --bench loaders` (a few minutes).

#[path = "../tests/loaders_common/mod.rs"]
mod common;

use criterion::{criterion_group, criterion_main, Criterion};
use dynray::io::{self, LoadOptions};
use dynray::verify::check_rays;
use dynray::Ray;
use dynray::{Accel, ObvhsBvh, ObvhsMode};
use dynray::{RenderSettings, Renderer};
use std::time::Duration;

const RES: u32 = 1024;
const CHECK_STRIDE: usize = 64;

const SCENES: [(&str, &str, &str); 5] = [
    ("gltf", "CesiumMan", "khronos_CesiumMan/CesiumMan.glb"),
    (
        "gltf",
        "RobotExpressive",
        "threejs_RobotExpressive/RobotExpressive.glb",
    ),
    (
        "gltf",
        "MultipleMorph",
        "bevy_multiple_morph_target_meshes/multiple_morph_target_meshes.gltf",
    ),
    ("gltf", "Fox", "khronos_Fox/Fox.glb"),
    ("objseq", "HorseGallop", "seq_horse_gallop"),
];

fn settings() -> RenderSettings {
    RenderSettings {
        width: RES,
        height: RES,
        tiles_per_thread: dynray::DEFAULT_TILES_PER_THREAD,
        aovs: Default::default(),
    }
}

fn bench_loaders(c: &mut Criterion) {
    let dir = common::assets();
    for (fmt, name, rel) in SCENES {
        let path = dir.join(rel);
        c.bench_function(&format!("load/{fmt}/{name}"), |b| {
            b.iter(|| io::load_scene(&path, &LoadOptions::default()).expect("load"))
        });
        let scene = io::load_scene(&path, &LoadOptions::default()).expect("load");
        let mut frame = scene.frame();
        let n = scene.frame_count().max(1);
        let mut f = 0u32;
        c.bench_function(&format!("evaluate/{fmt}/{name}"), |b| {
            b.iter(|| {
                f = (f + 7) % n;
                scene.evaluate(scene.frame_time(f), &mut frame);
            })
        });
        // One frame for scale: rebuild + 1024² trace, checked against the reference first.
        scene.evaluate(scene.frame_time(n / 2), &mut frame);
        let camera = scene.camera().at(frame.time());
        let mut accel = ObvhsBvh::new(ObvhsMode::Rebuild);
        accel.update(&frame).expect("update");
        let mut r = Renderer::new();
        r.trace(&accel, &frame, &camera, &settings())
            .expect("trace");
        let hits = r.hits_row_major();
        let basis = camera.basis(RES, RES);
        let (mut rays, mut got) = (Vec::new(), Vec::new());
        for y in (0..RES).step_by(CHECK_STRIDE) {
            for x in (0..RES).step_by(CHECK_STRIDE) {
                rays.push(Ray::new(basis.eye, basis.dir(x, y)));
                got.push(hits[(y * RES + x) as usize]);
            }
        }
        let (tally, _) = check_rays(&frame, &rays, &got);
        assert_eq!(tally.disagreements(), 0, "{name}: {tally}");
        assert!(
            got.iter().any(|h| h.is_some()),
            "{name}: the camera sees nothing"
        );
        c.bench_function(&format!("frame/obvhs-rebuild/{name}_{RES}"), |b| {
            b.iter(|| {
                accel.update(&frame).expect("update");
                r.trace(&accel, &frame, &camera, &settings())
                    .expect("trace")
            })
        });
    }
}

fn config() -> Criterion {
    Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
}

criterion_group! { name = benches; config = config(); targets = bench_loaders }
criterion_main!(benches);
