//! The 4-wide BVH on a real scene (`../shared/assets/composite_stage`, 135K triangles, its own
//! camera): `bvh/build` (binned SAH, parallel on the caller's pool), `bvh/refit` (one frame to
//! the next) and `bvh/trace_tile` (primary rays at `DYNRAY_BENCH_RES`², 512 by default, as
//! 8×8-ray frustum packets, on a one-thread pool). The traced frame is checked against the
//! f64 reference on sampled rays before it is timed.
//!
//! `cargo bench --bench bvh` (`DYNRAY_ASSETS` overrides the assets folder).

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use dynray::verify::check_rays;
use dynray::Ray;
use dynray::{Accel, BvhAccel, BvhMode};
use dynray::{Aovs, RenderSettings, Renderer};
use dynray::{Camera, Frame, Scene};
use std::hint::black_box;
use std::path::PathBuf;

fn assets() -> PathBuf {
    std::env::var_os("DYNRAY_ASSETS")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/assets"))
}

fn res() -> u32 {
    std::env::var("DYNRAY_BENCH_RES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(512)
}

fn settings(res: u32) -> RenderSettings {
    RenderSettings {
        width: res,
        height: res,
        tiles_per_thread: 32,
        aovs: Aovs::default(),
    }
}

/// The scene and two consecutive frames.
fn fixture() -> (Scene, Frame, Frame) {
    let path = assets().join("composite_stage/composite_stage.glb");
    let scene = dynray::io::load_scene(&path, &Default::default())
        .unwrap_or_else(|e| panic!("loading {}: {e}", path.display()));
    let mut a = scene.frame();
    let mut b = scene.frame();
    scene.evaluate(scene.frame_time(1), &mut a);
    scene.evaluate(scene.frame_time(2), &mut b);
    (scene, a, b)
}

/// Checks the BVH's tiles against the reference on sampled rays before timing.
fn validate(acc: &BvhAccel, frame: &Frame, cam: &Camera, res: u32) {
    let mut r = Renderer::<BvhAccel>::new();
    r.trace(acc, frame, cam, &settings(res)).expect("trace");
    let hits = r.hits_row_major();
    let b = cam.basis(res, res);
    let step = ((res * res) / 1500).max(1);
    let idx: Vec<u32> = (0..res * res).step_by(step as usize).collect();
    let rays: Vec<_> = idx
        .iter()
        .map(|&i| Ray::new(b.eye, b.dir(i % res, i / res)))
        .collect();
    let sampled: Vec<_> = idx.iter().map(|&i| hits[i as usize]).collect();
    let (tally, bad) = check_rays(frame, &rays, &sampled);
    assert!(bad.is_empty(), "bvh disagrees with the reference: {tally}");
    eprintln!("bvh on composite_stage {res}²: {tally}");
}

fn bench(c: &mut Criterion) {
    let (scene, f1, f2) = fixture();
    let mut g = c.benchmark_group("bvh");
    g.sample_size(10);
    g.throughput(Throughput::Elements(f1.len() as u64));
    g.bench_function("build/composite_stage", |b| {
        let mut acc = BvhAccel::new(BvhMode::Rebuild);
        b.iter(|| acc.update(black_box(&f1)).expect("build"))
    });
    g.bench_function("refit/composite_stage", |b| {
        let mut acc = BvhAccel::new(BvhMode::Refit);
        acc.rebuild_ratio = f32::INFINITY;
        acc.update(&f1).expect("build");
        let mut flip = false;
        b.iter(|| {
            flip = !flip;
            acc.update(black_box(if flip { &f2 } else { &f1 }))
                .expect("refit")
        })
    });
    let res = res();
    let mut acc = BvhAccel::new(BvhMode::Refit);
    acc.update(&f1).expect("build");
    let cam = scene.camera().at(scene.frame_time(1));
    validate(&acc, &f1, &cam, res);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    let mut r = Renderer::<BvhAccel>::new();
    g.throughput(Throughput::Elements(res as u64 * res as u64));
    g.bench_function(format!("trace_tile/composite_stage_{res}"), |b| {
        b.iter(|| {
            pool.install(|| {
                r.trace(&acc, &f1, &cam, &settings(res)).expect("trace");
            })
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
