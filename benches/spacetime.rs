//! Space-time kd-tree against the same box kd-tree rebuilt per frame and against the project's
//! per-frame SAH kd-tree (`kdtree-frustum`): preprocessing, per-frame update (rebuild),
//! and single-threaded trace of 128² camera rays, ray by ray (`trace/…`) and as 32² tiles
//! (`trace_tiles/…`: the space-time tree's sub-tile beams, entry points and 4-ray packets; the
//! kd-tree's frustum traversal and 16-ray packets). Fixtures are checked against the f64
//! reference on a subset of rays before anything is timed (tiles: against the single-ray hits).

use criterion::{criterion_group, criterion_main, Criterion};
use dynray::procedural::Procedural;
use dynray::verify::check_rays;
use dynray::{Accel, Scratch, TileRays};
use dynray::{Frame, Scene};
use dynray::{Hit, Ray};
use dynray::{KdMode, KdTreeAccel};
use dynray::{PerFrameBoxKd, SpaceTimeKd, SpaceTimeParams};
use glam::Vec3A;
use std::hint::black_box;
use std::time::Duration;

const RES: u32 = 128;
const TRIS: usize = 8_000;
const TILE: u32 = 32;

/// The camera's rays at `t` as `TILE × TILE` tiles: (eye, directions of each tile).
fn tiles(scene: &Scene, t: f32) -> (Vec3A, Vec<Vec<Vec3A>>) {
    let b = scene.camera().at(t).basis(RES, RES);
    let mut out = Vec::new();
    for ty in (0..RES).step_by(TILE as usize) {
        for tx in (0..RES).step_by(TILE as usize) {
            out.push(
                (0..TILE * TILE)
                    .map(|i| b.dir(tx + i % TILE, ty + i / TILE))
                    .collect(),
            );
        }
    }
    (b.eye, out)
}

/// Hits of every tile, tile after tile.
fn trace_tiles<A: Accel>(
    a: &A,
    f: &Frame,
    (eye, tiles): &(Vec3A, Vec<Vec<Vec3A>>),
    s: &mut A::Scratch,
) -> Vec<Option<Hit>> {
    let mut out = vec![None; tiles.iter().map(Vec::len).sum()];
    for (dirs, o) in tiles.iter().zip(out.chunks_mut((TILE * TILE) as usize)) {
        let tile = TileRays {
            origin: *eye,
            dirs,
            width: TILE,
            t_max: f32::INFINITY,
        };
        a.trace_tile(f, &tile, o, s);
    }
    out
}

fn rays(scene: &Scene, t: f32) -> Vec<Ray> {
    let b = scene.camera().at(t).basis(RES, RES);
    (0..RES * RES)
        .map(|i| Ray::new(b.eye, b.dir(i % RES, i / RES)))
        .collect()
}

fn trace<A: Accel>(a: &A, f: &Frame, rays: &[Ray], s: &mut A::Scratch) -> usize {
    rays.iter()
        .filter(|r| a.intersect(f, r, s).is_some())
        .count()
}

fn validate<A: Accel>(a: &A, f: &Frame, rays: &[Ray]) {
    let sub: Vec<Ray> = rays.iter().step_by(17).copied().collect();
    let mut s = A::Scratch::default();
    let hits: Vec<Option<Hit>> = sub.iter().map(|r| a.intersect(f, r, &mut s)).collect();
    let (tally, _) = check_rays(f, &sub, &hits);
    assert_eq!(tally.disagreements(), 0, "{}: {tally}", a.name());
    let _ = s.counters();
}

fn bench(c: &mut Criterion) {
    for p in [Procedural::Twister, Procedural::Marbles, Procedural::Wave] {
        let scene = p.build(TRIS, 1).expect("scene");
        let name = format!("{}_{}k", scene.name(), TRIS / 1000);
        let params = SpaceTimeParams::default();
        let mut g = c.benchmark_group("prep");
        g.sample_size(10).measurement_time(Duration::from_secs(8));
        g.bench_function(format!("spacetime/{name}"), |b| {
            b.iter(|| SpaceTimeKd::build(black_box(&scene), params).expect("build"))
        });
        g.finish();

        let mut st = SpaceTimeKd::build(&scene, params).expect("build");
        let mut base = PerFrameBoxKd::default();
        let mut kd = KdTreeAccel::new(KdMode::Frustum);
        let mut frame = scene.frame();
        let t = scene.frame_time(scene.frame_count() / 2);
        scene.evaluate(t, &mut frame);
        st.update(&frame).expect("update");
        base.update(&frame).expect("update");
        kd.update(&frame).expect("update");
        let rs = rays(&scene, t);
        validate(&st, &frame, &rs);
        validate(&base, &frame, &rs);
        validate(&kd, &frame, &rs);

        let mut g = c.benchmark_group("update");
        g.sample_size(20).measurement_time(Duration::from_secs(3));
        g.bench_function(format!("spacetime/{name}"), |b| {
            b.iter(|| st.update(black_box(&frame)).expect("update"))
        });
        g.bench_function(format!("boxkd_rebuild/{name}"), |b| {
            b.iter(|| base.update(black_box(&frame)).expect("update"))
        });
        g.bench_function(format!("kdtree_rebuild/{name}"), |b| {
            b.iter(|| kd.update(black_box(&frame)).expect("update"))
        });
        g.finish();

        let mut g = c.benchmark_group("trace");
        g.sample_size(10).measurement_time(Duration::from_secs(4));
        let mut s = Default::default();
        g.bench_function(format!("spacetime/{name}_{RES}"), |b| {
            b.iter(|| trace(&st, &frame, black_box(&rs), &mut s))
        });
        let mut s = Default::default();
        g.bench_function(format!("boxkd/{name}_{RES}"), |b| {
            b.iter(|| trace(&base, &frame, black_box(&rs), &mut s))
        });
        g.finish();

        // Tiles: the same rays (tile-major order), checked against the single-ray hits.
        let tl = tiles(&scene, t);
        let single: Vec<Option<Hit>> =
            tl.1.iter()
                .flatten()
                .map(|&d| st.intersect(&frame, &Ray::new(tl.0, d), &mut Default::default()))
                .collect();
        assert_eq!(
            trace_tiles(&st, &frame, &tl, &mut Default::default()),
            single
        );
        let (tally, _) = check_rays(
            &frame,
            &tl.1
                .iter()
                .flatten()
                .map(|&d| Ray::new(tl.0, d))
                .collect::<Vec<_>>(),
            &trace_tiles(&kd, &frame, &tl, &mut Default::default()),
        );
        assert_eq!(tally.disagreements(), 0, "kdtree-frustum tiles: {tally}");
        let mut g = c.benchmark_group("trace_tiles");
        g.sample_size(10).measurement_time(Duration::from_secs(4));
        let mut s = Default::default();
        g.bench_function(format!("spacetime/{name}_{RES}"), |b| {
            b.iter(|| trace_tiles(&st, &frame, black_box(&tl), &mut s))
        });
        let mut s = Default::default();
        g.bench_function(format!("boxkd/{name}_{RES}"), |b| {
            b.iter(|| trace_tiles(&base, &frame, black_box(&tl), &mut s))
        });
        let mut s = Default::default();
        g.bench_function(format!("kdtree_frustum/{name}_{RES}"), |b| {
            b.iter(|| trace_tiles(&kd, &frame, black_box(&tl), &mut s))
        });
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
