//! Criterion suite of the baselines: `build/obvhs-<mode>/<scene>`, `update/<accel>/<scene>`,
//! `trace/<accel>_<mode>/<scene>_<res>` (and the Embree rows with `--features embree`).
//!
//! Fixed seeds; 20K-triangle procedural scenes at 256²; every fixture is first checked against the
//! f64 reference on a sample of rays, and the bench panics rather than time a wrong structure.
//! Run: `cargo bench --bench baselines [--features embree]` (a few minutes on 2 cores).

use criterion::{criterion_group, criterion_main, Criterion};
use dynray::procedural::Procedural;
use dynray::verify::check_rays;
use dynray::Ray;
use dynray::{Accel, ObvhsBvh, ObvhsMode};
use dynray::{Frame, Scene};
use dynray::{RenderSettings, Renderer};
use std::time::Duration;

const TRIS: usize = 20_000;
const RES: u32 = 256;
const CHECK_STRIDE: u32 = 16;

struct Fixture {
    name: &'static str,
    scene: Scene,
    frames: [Frame; 2],
}

fn fixtures() -> Vec<Fixture> {
    [Procedural::Wave, Procedural::Marbles, Procedural::Twister]
        .into_iter()
        .map(|p| {
            let scene = p.build(TRIS, 1).expect("scene");
            let n = scene.frame_count().max(2);
            let mut a = scene.frame();
            let mut b = scene.frame();
            scene.evaluate(scene.frame_time(0), &mut a);
            scene.evaluate(scene.frame_time(n / 2), &mut b);
            Fixture {
                name: p.name(),
                scene,
                frames: [a, b],
            }
        })
        .collect()
}

fn settings() -> RenderSettings {
    RenderSettings {
        width: RES,
        height: RES,
        tiles_per_thread: dynray::DEFAULT_TILES_PER_THREAD,
        aovs: Default::default(),
    }
}

/// Panics unless `accel` (updated on `frame`) agrees with the reference on every
/// `CHECK_STRIDE`-th pixel of each row and column.
fn check<A: Accel>(accel: &A, fx: &Fixture, frame: &Frame) {
    let camera = fx.scene.camera().at(frame.time());
    let mut r = Renderer::new();
    r.trace(accel, frame, &camera, &settings()).expect("trace");
    let hits = r.hits_row_major();
    let basis = camera.basis(RES, RES);
    let mut rays = Vec::new();
    let mut got = Vec::new();
    for y in (0..RES).step_by(CHECK_STRIDE as usize) {
        for x in (0..RES).step_by(CHECK_STRIDE as usize) {
            rays.push(Ray::new(basis.eye, basis.dir(x, y)));
            got.push(hits[(y * RES + x) as usize]);
        }
    }
    let (tally, _) = check_rays(frame, &rays, &got);
    assert_eq!(
        tally.disagreements(),
        0,
        "{} on {}: {tally}",
        accel.name(),
        fx.name
    );
}

const MODES: [ObvhsMode; 3] = [ObvhsMode::Rebuild, ObvhsMode::Refit, ObvhsMode::Cwbvh];

fn bench_obvhs(c: &mut Criterion) {
    for fx in fixtures() {
        for mode in MODES {
            let mut accel = ObvhsBvh::new(mode);
            accel.update(&fx.frames[0]).expect("update");
            check(&accel, &fx, &fx.frames[0]);
            accel.update(&fx.frames[1]).expect("update");
            check(&accel, &fx, &fx.frames[1]);

            if mode != ObvhsMode::Refit {
                c.bench_function(&format!("build/{}/{}", mode.name(), fx.name), |b| {
                    b.iter(|| {
                        let mut a = ObvhsBvh::new(mode);
                        a.update(&fx.frames[0]).expect("update")
                    })
                });
            }
            let mut which = 0;
            c.bench_function(&format!("update/{}/{}", mode.name(), fx.name), |b| {
                b.iter(|| {
                    which ^= 1;
                    accel.update(&fx.frames[which]).expect("update")
                })
            });
            accel.update(&fx.frames[1]).expect("update");
            let camera = fx.scene.camera().at(fx.frames[1].time());
            let mut r = Renderer::new();
            c.bench_function(&format!("trace/{}/{}_{RES}", mode.name(), fx.name), |b| {
                b.iter(|| {
                    r.trace(&accel, &fx.frames[1], &camera, &settings())
                        .expect("trace")
                })
            });
        }
    }
}

#[cfg(feature = "embree")]
fn bench_embree(c: &mut Criterion) {
    use dynray::{EmbreeAccel, EmbreeBuild, EmbreePacket};
    for fx in fixtures() {
        for (build, tag) in [
            (EmbreeBuild::Low, "embree-low"),
            (EmbreeBuild::Refit, "embree-refit"),
        ] {
            let mut accel = EmbreeAccel::new(build, EmbreePacket::Single);
            accel.update(&fx.frames[0]).expect("update");
            check(&accel, &fx, &fx.frames[0]);
            let mut which = 0;
            c.bench_function(&format!("update/{tag}/{}", fx.name), |b| {
                b.iter(|| {
                    which ^= 1;
                    accel.update(&fx.frames[which]).expect("update")
                })
            });
        }
        for (packet, tag) in [
            (EmbreePacket::Single, "embree-low-1"),
            (EmbreePacket::Packet16, "embree-low-16"),
        ] {
            let mut accel = EmbreeAccel::new(EmbreeBuild::Low, packet);
            accel.update(&fx.frames[1]).expect("update");
            check(&accel, &fx, &fx.frames[1]);
            let camera = fx.scene.camera().at(fx.frames[1].time());
            let mut r = Renderer::new();
            c.bench_function(&format!("trace/{tag}/{}_{RES}", fx.name), |b| {
                b.iter(|| {
                    r.trace(&accel, &fx.frames[1], &camera, &settings())
                        .expect("trace")
                })
            });
        }
    }
}

#[cfg(not(feature = "embree"))]
fn bench_embree(_c: &mut Criterion) {
    eprintln!("baselines: Embree rows need `--features embree`");
}

fn config() -> Criterion {
    Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
}

criterion_group! {
    name = baselines;
    config = config();
    targets = bench_obvhs, bench_embree
}
criterion_main!(baselines);
