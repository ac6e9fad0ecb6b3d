//! kd-tree build and trace benches.
//!
//! * `build/kdtree/<scene>_<N>`: SAH build (perfect splits) for N = 10K, 100K (and 1M with
//!   `DYNRAY_BENCH_1M=1`); the growth from 10K to 100K to 1M shows N log N behaviour.
//! * `build/kdtree_fast/<scene>_<N>`: the `fast()` preset with box clipping.
//! * `trace/kdtree_{single,packet,frustum}/<scene>_<res>`: primary rays of the scene camera at
//!   `res²` (1024 by default, `DYNRAY_BENCH_RES` to change) on 100K triangles, traced on a
//!   one-thread rayon pool so that mode ratios are not disturbed by other load.
//!
//! Before timing, every trace fixture is checked against the f64 reference on a sample of rays,
//! and (with `--features stats`) steps, leaves and triangle tests per ray are printed.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use dynray::procedural::Procedural;
use dynray::Accel;
use dynray::Frame;
use dynray::Ray;
use dynray::{Aovs, RenderSettings, Renderer};
use dynray::{KdMode, KdParams, KdTree, KdTreeAccel, TriangleBoxPrims, TrianglePrims};
use std::hint::black_box;

fn frame_of(p: Procedural, n: usize) -> (dynray::Scene, Frame) {
    let scene = p.build(n, 1).expect("scene");
    let mut frame = scene.frame();
    let t = 0.5 * (scene.time_range().0 + scene.time_range().1);
    scene.evaluate(t, &mut frame);
    (scene, frame)
}

fn label(n: usize) -> String {
    if n >= 1_000_000 {
        format!("{}M", n / 1_000_000)
    } else {
        format!("{}K", n / 1000)
    }
}

fn build(c: &mut Criterion) {
    let mut sizes = vec![10_000, 100_000];
    if std::env::var("DYNRAY_BENCH_1M").is_ok() {
        sizes.push(1_000_000);
    }
    let mut g = c.benchmark_group("build/kdtree");
    g.sample_size(10);
    for p in [Procedural::Wave, Procedural::Marbles, Procedural::Twister] {
        for &n in &sizes {
            let (_, frame) = frame_of(p, n);
            let mut tree = KdTree::new();
            let params = KdParams::default();
            let st = tree
                .rebuild(&TrianglePrims(&frame), &params)
                .expect("build");
            if n <= 10_000 {
                tree.validate(&TrianglePrims(&frame)).expect("validate");
            }
            eprintln!("{}_{}: {st:?}", p.name(), label(n));
            g.throughput(Throughput::Elements(frame.len() as u64));
            g.bench_function(
                BenchmarkId::from_parameter(format!("{}_{}", p.name(), label(n))),
                |b| {
                    b.iter(|| {
                        tree.rebuild(&TrianglePrims(black_box(&frame)), &params)
                            .expect("build")
                    })
                },
            );
        }
    }
    g.finish();
    let mut g = c.benchmark_group("build/kdtree_fast");
    g.sample_size(10);
    for p in [Procedural::Wave, Procedural::Marbles, Procedural::Twister] {
        for &n in &sizes {
            let (_, frame) = frame_of(p, n);
            let mut tree = KdTree::new();
            let params = KdParams::fast();
            g.throughput(Throughput::Elements(frame.len() as u64));
            g.bench_function(
                BenchmarkId::from_parameter(format!("{}_{}", p.name(), label(n))),
                |b| {
                    b.iter(|| {
                        tree.rebuild(&TriangleBoxPrims(black_box(&frame)), &params)
                            .expect("build")
                    })
                },
            );
        }
    }
    g.finish();
}

fn trace(c: &mut Criterion) {
    let res: u32 = std::env::var("DYNRAY_BENCH_RES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1024);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    let settings = RenderSettings {
        width: res,
        height: res,
        tiles_per_thread: 64,
        aovs: Aovs::default(),
    };
    for p in [Procedural::Wave, Procedural::Marbles, Procedural::Twister] {
        let (scene, frame) = frame_of(p, 100_000);
        let cam = scene.camera().at(frame.time());
        let basis = cam.basis(res, res);
        for (mode, name) in [
            (KdMode::Single, "single"),
            (KdMode::Packet, "packet"),
            (KdMode::Frustum, "frustum"),
        ] {
            let mut acc = KdTreeAccel::new(mode);
            acc.update(&frame).expect("build");
            let mut r = Renderer::new();
            pool.install(|| r.trace(&acc, &frame, &cam, &settings))
                .expect("trace");
            let counters = r.take_counters();
            // Check a sample of the image against the reference before timing.
            let step = (res * res / 200).max(1);
            let idx: Vec<u32> = (0..res * res).step_by(step as usize).collect();
            let rays: Vec<Ray> = idx
                .iter()
                .map(|&i| Ray::new(basis.eye, basis.dir(i % res, i / res)))
                .collect();
            let hits: Vec<_> = idx.iter().map(|&i| r.hit_at(i % res, i / res)).collect();
            let (tally, _) = dynray::verify::check_rays(&frame, &rays, &hits);
            assert_eq!(tally.disagreements(), 0, "{} {name}: {tally:?}", p.name());
            let rays_n = counters.rays.max(1) as f64;
            eprintln!(
                "{}_{res} {name}: {} rays checked ok; per ray: steps {:.2}, leaves {:.2}, tri tests {:.2}, entry depth {:.2}, fallbacks {}",
                p.name(),
                rays.len(),
                counters.steps as f64 / rays_n,
                counters.cells as f64 / rays_n,
                counters.tri_tests as f64 / rays_n,
                counters.entry_depth as f64 / rays_n,
                counters.fallbacks
            );
            let mut g = c.benchmark_group(format!("trace/kdtree_{name}"));
            g.sample_size(10);
            g.throughput(Throughput::Elements((res * res) as u64));
            g.bench_function(
                BenchmarkId::from_parameter(format!("{}_{res}", p.name())),
                |b| {
                    b.iter(|| {
                        pool.install(|| r.trace(&acc, black_box(&frame), &cam, &settings))
                            .expect("trace")
                    })
                },
            );
            g.finish();
        }
    }
}

criterion_group!(benches, build, trace);
criterion_main!(benches);
