//! Per-frame grid: rebuild and trace benchmarks.
//!
//! `cargo bench --bench grid` — criterion groups `build/grid/<scene>_<N>` (also `grid-1t` on a
//! one-thread pool and `grid-exact` with exact triangle–box overlap), `trace/grid/<scene>_<N>`,
//! `trace/grid-cgt<P>/<scene>_<N>` (1024² primary rays) and `frame/grid-cgt/<scene>_<N>`
//! (rebuild + trace). Every fixture is checked against the f64 reference on sampled rays first.
//!
//! `GRID_REPORT=1 cargo bench --bench grid [--features stats]` instead prints one table (best of
//! a few runs, all variants in the same run, so ratios are comparable on a noisy machine), with
//! per-ray counters when the `stats` feature is on. `GRID_SIZES=10000,100000` and
//! `GRID_RES=1024` choose the fixtures. `GRID_REPORT=lambda` prints frame time against λ,
//! `GRID_REPORT=rebuild` only the rebuild table.

use criterion::{criterion_group, BenchmarkId, Criterion, Throughput};
use dynray::procedural::Procedural;
use dynray::verify::check_rays;
use dynray::Ray;
use dynray::{Accel, Counters, Grid, GridConfig, Traversal};
use dynray::{Aovs, RenderSettings, Renderer};
use dynray::{Camera, Frame, Scene};
use std::time::{Duration, Instant};

const SCENES: [Procedural; 3] = [Procedural::Wave, Procedural::Marbles, Procedural::Twister];

fn env_list(name: &str, default: &[usize]) -> Vec<usize> {
    std::env::var(name)
        .ok()
        .map(|s| s.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        .unwrap_or_else(|| default.to_vec())
}

fn settings(res: u32) -> RenderSettings {
    RenderSettings {
        width: res,
        height: res,
        tiles_per_thread: 16,
        aovs: Aovs::default(),
    }
}

fn fixture(p: Procedural, n: usize) -> (Scene, Frame, Camera) {
    let scene = p.build(n, 1).expect("scene");
    let mut frame = scene.frame();
    let t = scene.time_range().0 + 0.6 * (scene.time_range().1 - scene.time_range().0);
    scene.evaluate(t, &mut frame);
    let cam = scene.camera().at(t);
    (scene, frame, cam)
}

fn with(traversal: Traversal, f: impl FnOnce(&mut GridConfig)) -> Grid {
    let mut c = GridConfig {
        traversal,
        ..GridConfig::default()
    };
    f(&mut c);
    Grid::new(c)
}

/// Checks the grid against the reference on sampled rays of the fixture before it is timed.
fn validate(g: &Grid, frame: &Frame, cam: &Camera, res: u32) {
    let mut r = Renderer::<Grid>::new();
    r.trace(g, frame, cam, &settings(res)).expect("trace");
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
    assert!(
        bad.is_empty(),
        "{} disagrees with the reference: {tally}",
        g.name()
    );
}

fn best_of(runs: usize, mut f: impl FnMut()) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..runs {
        let t = Instant::now();
        f();
        best = best.min(t.elapsed().as_secs_f64());
    }
    best
}

fn report() {
    build_table();
    trace_table();
}

/// The rebuild table of [`report`] (`GRID_REPORT=rebuild` prints only it): rebuilds on
/// one thread and on the global pool (best of 20: a rebuild takes a few ms, and the best shows
/// what the machine does when the other core is not taken), and the exact-overlap build.
fn build_table() {
    let sizes = env_list("GRID_SIZES", &[10_000, 100_000]);
    let res = env_list("GRID_RES", &[1024])[0] as u32;
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    let threads = rayon::current_num_threads();
    println!("threads: {threads}, image {res}x{res}");
    println!("| scene | tris | refs/tri | build ms 1t | build ms {threads}t | ms/100K 1t | ms/100K {threads}t | exact build ms {threads}t | exact refs/tri |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for p in SCENES {
        for &n in &sizes {
            let (_, frame, _) = fixture(p, n);
            let mut g = Grid::default();
            let st = g.update(&frame).expect("build");
            let t1 = one.install(|| best_of(20, || drop(g.update(&frame))));
            let t2 = best_of(20, || drop(g.update(&frame)));
            let mut ge = with(Traversal::Dda, |c| c.exact_overlap = true);
            let se = ge.update(&frame).expect("build");
            let te = best_of(3, || drop(ge.update(&frame)));
            let per = 1e5 / frame.len() as f64 * 1e3;
            println!(
                "| {} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} |",
                p.name(),
                frame.len(),
                st.refs as f64 / frame.len() as f64,
                t1 * 1e3,
                t2 * 1e3,
                t1 * per,
                t2 * per,
                te * 1e3,
                se.refs as f64 / frame.len() as f64
            );
        }
    }
}

/// The trace table of [`report`]: Mrays/s and per-ray counters of every traversal variant.
fn trace_table() {
    let sizes = env_list("GRID_SIZES", &[10_000, 100_000]);
    let res = env_list("GRID_RES", &[1024])[0] as u32;
    println!();
    println!("| scene | tris | variant | Mrays/s | vs dda | frame ms (build+trace) | tri tests/ray | cells/ray | mailbox hits/ray | culled/ray | fallbacks |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    let mut variants: Vec<(String, Grid)> = vec![("dda".into(), Grid::dda())];
    for p in [2, 4, 8, 16] {
        variants.push((format!("cgt{p}"), Grid::cgt(p).expect("cgt")));
    }
    variants.push((
        "cgt16 no cull".into(),
        with(Traversal::Cgt { packet: 16 }, |c| c.frustum_cull = false),
    ));
    variants.push((
        "cgt16 no cull, no mailbox".into(),
        with(Traversal::Cgt { packet: 16 }, |c| {
            c.frustum_cull = false;
            c.mailbox = false
        }),
    ));
    variants.push((
        "dda no mailbox".into(),
        with(Traversal::Dda, |c| c.mailbox = false),
    ));
    for p in SCENES {
        for &n in &sizes {
            let (_, frame, cam) = fixture(p, n);
            let mut dda_rate = 0.0;
            for (name, g) in variants.iter_mut() {
                g.update(&frame).expect("build");
                validate(g, &frame, &cam, 128);
                let mut r = Renderer::<Grid>::new();
                r.trace(g, &frame, &cam, &settings(res)).expect("trace");
                let _ = r.take_counters();
                let t = best_of(3, || drop(r.trace(g, &frame, &cam, &settings(res))));
                let tb = best_of(3, || drop(g.update(&frame)));
                let c: Counters = r.take_counters();
                let rays = (res * res) as f64;
                let runs = 3.0;
                let rate = rays / t / 1e6;
                if name == "dda" {
                    dda_rate = rate;
                }
                let per = |x: u64| x as f64 / (rays * runs);
                println!(
                    "| {} | {} | {} | {:.2} | {:.1}x | {:.1} | {:.2} | {:.2} | {:.2} | {:.2} | {} |",
                    p.name(),
                    frame.len(),
                    name,
                    rate,
                    rate / dda_rate,
                    (t + tb) * 1e3,
                    per(c.tri_tests),
                    per(c.cells),
                    per(c.mailbox_hits),
                    per(c.culled),
                    c.fallbacks
                );
            }
        }
    }
    if !cfg!(feature = "stats") {
        println!("(counters are zero without `--features stats`)");
    }
}

/// `GRID_REPORT=build`: four rebuilds (`BUILDS=N` for N) of each fixture and nothing else (for
/// `valgrind --tool=callgrind --toggle-collect='*rebuild*'` instruction counts).
fn build_only() {
    for p in SCENES {
        for n in env_list("GRID_SIZES", &[10_000, 100_000]) {
            let (_, frame, _) = fixture(p, n);
            let mut g = Grid::default();
            for _ in 0..std::env::var("BUILDS")
                .ok()
                .and_then(|v| v.parse().ok())
                .unwrap_or(4)
            {
                g.update(&frame).expect("build");
            }
            println!("{} {} built", p.name(), frame.len());
        }
    }
}

/// `GRID_REPORT=lambda`: frame time (rebuild + CGT 16×16 trace) against λ.
fn lambda_sweep() {
    let sizes = env_list("GRID_SIZES", &[16_000, 100_000]);
    let res = env_list("GRID_RES", &[1024])[0] as u32;
    let lambdas = [1.0f32, 1.5, 2.0, 3.0, 4.0];
    println!("frame ms (rebuild + cgt16 trace, {res}x{res}) against lambda");
    println!(
        "| scene | tris | {} |",
        lambdas.map(|l| format!("λ={l}")).join(" | ")
    );
    println!("|---|---|{}", "---|".repeat(lambdas.len()));
    for p in SCENES {
        for &n in &sizes {
            let (_, frame, cam) = fixture(p, n);
            let mut row = Vec::new();
            for &lambda in &lambdas {
                let mut g = with(Traversal::Cgt { packet: 16 }, |c| c.lambda = lambda);
                g.update(&frame).expect("build");
                let mut r = Renderer::<Grid>::new();
                let t = best_of(3, || {
                    drop(g.update(&frame));
                    drop(r.trace(&g, &frame, &cam, &settings(res)));
                });
                row.push(format!("{:.1}", t * 1e3));
            }
            println!("| {} | {} | {} |", p.name(), frame.len(), row.join(" | "));
        }
    }
}

fn bench_build(c: &mut Criterion) {
    let mut g = c.benchmark_group("build");
    g.sample_size(10).measurement_time(Duration::from_secs(2));
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    for p in SCENES {
        for n in env_list("GRID_SIZES", &[10_000, 100_000]) {
            let (_, frame, cam) = fixture(p, n);
            let id = format!("{}_{}", p.name(), n);
            let mut grid = Grid::default();
            grid.update(&frame).expect("build");
            validate(&grid, &frame, &cam, 64);
            g.throughput(Throughput::Elements(frame.len() as u64));
            g.bench_function(BenchmarkId::new("grid", &id), |b| {
                b.iter(|| grid.update(&frame))
            });
            g.bench_function(BenchmarkId::new("grid-1t", &id), |b| {
                b.iter(|| one.install(|| grid.update(&frame)))
            });
            let mut exact = with(Traversal::Dda, |c| c.exact_overlap = true);
            g.bench_function(BenchmarkId::new("grid-exact", &id), |b| {
                b.iter(|| exact.update(&frame))
            });
        }
    }
    g.finish();
}

fn bench_trace(c: &mut Criterion) {
    let res = env_list("GRID_RES", &[1024])[0] as u32;
    let mut g = c.benchmark_group("trace");
    g.sample_size(10).measurement_time(Duration::from_secs(3));
    g.throughput(Throughput::Elements((res * res) as u64));
    for p in SCENES {
        for n in env_list("GRID_SIZES", &[10_000, 100_000]) {
            let (_, frame, cam) = fixture(p, n);
            let id = format!("{}_{}", p.name(), n);
            let mut grids = vec![Grid::dda()];
            for k in [2, 4, 8, 16] {
                grids.push(Grid::cgt(k).expect("cgt"));
            }
            for grid in grids.iter_mut() {
                let name = grid.name();
                grid.update(&frame).expect("build");
                validate(grid, &frame, &cam, 128);
                let mut r = Renderer::<Grid>::new();
                g.bench_function(BenchmarkId::new(name.as_str(), &id), |b| {
                    b.iter(|| r.trace(grid, &frame, &cam, &settings(res)).expect("trace"))
                });
            }
        }
    }
    g.finish();
    let mut g = c.benchmark_group("frame");
    g.sample_size(10).measurement_time(Duration::from_secs(3));
    for p in SCENES {
        for n in env_list("GRID_SIZES", &[10_000, 100_000]) {
            let (_, frame, cam) = fixture(p, n);
            let id = format!("{}_{}", p.name(), n);
            let mut grid = Grid::cgt(16).expect("cgt");
            let mut r = Renderer::<Grid>::new();
            g.bench_function(BenchmarkId::new("grid-cgt", &id), |b| {
                b.iter(|| {
                    grid.update(&frame).expect("build");
                    r.trace(&grid, &frame, &cam, &settings(res)).expect("trace")
                })
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench_build, bench_trace);

fn main() {
    match std::env::var("GRID_REPORT").as_deref() {
        Ok("lambda") => return lambda_sweep(),
        Ok("build") => return build_only(),
        Ok("rebuild") => return build_table(),
        Ok(_) => return report(),
        Err(_) => {}
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
