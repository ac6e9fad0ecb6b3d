//! Baseline tracing benchmarks: the f64 reference and the f32 brute force on every procedural
//! scene, and the tile pool's scaling from 1 to 2 threads.
//!
//! `cargo bench --bench trace` — groups `trace/reference/<scene>_<res>`,
//! `trace/brute/<scene>_<res>`, `tiles/brute/<threads>t`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use dynray::procedural::Procedural;
use dynray::verify::check_rays;
use dynray::{Accel, BruteF32, Reference};
use dynray::{Aovs, RenderSettings, Renderer};
use std::time::Duration;

fn settings(res: u32, k: u32) -> RenderSettings {
    RenderSettings {
        width: res,
        height: res,
        tiles_per_thread: k,
        aovs: Aovs::default(),
    }
}

/// Checks the structure against the reference on the fixture before it is timed.
fn validate<A: Accel>(accel: &A, scene: &dynray::Scene, frame: &dynray::Frame, res: u32) {
    let cam = scene.camera().at(frame.time());
    let mut r = Renderer::<A>::new();
    r.trace(accel, frame, &cam, &settings(res, 8))
        .expect("trace");
    let hits = r.hits_row_major();
    let b = cam.basis(res, res);
    let rays: Vec<_> = (0..res * res)
        .step_by(3)
        .map(|i| dynray::Ray::new(b.eye, b.dir(i % res, i / res)))
        .collect();
    let sampled: Vec<_> = (0..res * res)
        .step_by(3)
        .map(|i| hits[i as usize])
        .collect();
    let (tally, bad) = check_rays(frame, &rays, &sampled);
    assert!(
        bad.is_empty(),
        "{} disagrees with the reference: {tally}",
        accel.name()
    );
}

fn bench_trace(c: &mut Criterion) {
    let mut g = c.benchmark_group("trace");
    g.sample_size(10).measurement_time(Duration::from_secs(3));
    for p in Procedural::ALL {
        let scene = p.build(1_000, 1).expect("scene");
        let mut frame = scene.frame();
        scene.evaluate(0.8, &mut frame);
        let cam = scene.camera().at(0.8);
        for (accel_name, res) in [("reference", 32u32), ("brute", 64)] {
            g.throughput(Throughput::Elements((res * res) as u64));
            let id = BenchmarkId::new(accel_name, format!("{}_{res}", p.name()));
            if accel_name == "reference" {
                let mut r = Renderer::<Reference>::new();
                g.bench_function(id, |b| {
                    b.iter(|| {
                        r.trace(&Reference, &frame, &cam, &settings(res, 16))
                            .expect("trace")
                    })
                });
            } else {
                let a = BruteF32::default();
                validate(&a, &scene, &frame, res);
                let mut r = Renderer::<BruteF32>::new();
                g.bench_function(id, |b| {
                    b.iter(|| {
                        r.trace(&a, &frame, &cam, &settings(res, 16))
                            .expect("trace")
                    })
                });
            }
        }
    }
    g.finish();
}

fn bench_tiles(c: &mut Criterion) {
    let mut g = c.benchmark_group("tiles");
    g.sample_size(10).measurement_time(Duration::from_secs(4));
    let scene = Procedural::Twister.build(1_000, 1).expect("scene");
    let mut frame = scene.frame();
    scene.evaluate(0.5, &mut frame);
    let cam = scene.camera().at(0.5);
    let a = BruteF32::default();
    for threads in [1usize, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        let mut r = Renderer::<BruteF32>::new();
        g.throughput(Throughput::Elements(96 * 96));
        g.bench_function(BenchmarkId::new("brute", format!("{threads}t")), |b| {
            b.iter(|| pool.install(|| r.trace(&a, &frame, &cam, &settings(96, 32)).expect("trace")))
        });
    }
    g.finish();
}

criterion_group!(benches, bench_trace, bench_tiles);
criterion_main!(benches);
