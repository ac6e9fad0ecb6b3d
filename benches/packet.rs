//! Packet kernels: `packet/slab/<variant>` and `packet/tri/<variant>`, each the same 256 rays
//! against the same 64 boxes / triangles, so the per-element throughputs compare directly:
//! `scalar4x` (one scalar call per ray), `sse4` (4-lane `F32x4` packets on this build's backend,
//! see `dynray::kernels::BACKEND`), `avx2_8`, `avx512_16` (when the CPU has them). Before timing,
//! every variant's answers are checked against the scalar kernels.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use dynray::kernels::{intersect_f32, RayPre};
use dynray::kernels::{
    intersect_tri4, intersect_tri_n_isa, slab4, slab_n_isa, Isa, RayN, RayPre4, RayPreN, BACKEND,
};
use dynray::procedural::Rng;
use dynray::Ray4;
use dynray::{Aabb, Ray};
use glam::Vec3A;
use std::hint::black_box;
use std::time::Duration;

const RAYS: usize = 256;
const PRIMS: usize = 64;

/// Coherent primary-like rays (a 16×16 tile of a pinhole camera) and boxes / triangles around
/// the view direction, about half of them hit.
fn fixture() -> (Vec<Ray>, Vec<Aabb>, Vec<[Vec3A; 3]>) {
    let mut r = Rng::new(7);
    let o = Vec3A::new(0.1, 0.2, -5.0);
    let rays = (0..RAYS)
        .map(|i| {
            let (x, y) = ((i % 16) as f32 / 16.0 - 0.5, (i / 16) as f32 / 16.0 - 0.5);
            Ray::new(o, Vec3A::new(x * 0.4, y * 0.4, 1.0))
        })
        .collect();
    let boxes = (0..PRIMS)
        .map(|_| {
            let c = Vec3A::new(r.range(-1.5, 1.5), r.range(-1.5, 1.5), r.range(-1.0, 3.0));
            let h = Vec3A::new(r.range(0.05, 0.6), r.range(0.05, 0.6), r.range(0.05, 0.6));
            Aabb::new(c - h, c + h)
        })
        .collect();
    let tris = (0..PRIMS)
        .map(|_| {
            let c = Vec3A::new(r.range(-1.2, 1.2), r.range(-1.2, 1.2), r.range(-1.0, 3.0));
            [0, 1, 2].map(|_| c + r.unit_vec() * 0.8)
        })
        .collect();
    (rays, boxes, tris)
}

fn wide_isas() -> Vec<(Isa, &'static str)> {
    let mut v = Vec::new();
    if Isa::Avx2.is_available() {
        v.push((Isa::Avx2, "avx2_8"));
    }
    if Isa::Avx512.is_available() {
        v.push((Isa::Avx512, "avx512_16"));
    }
    v
}

fn slab_count_scalar(rays: &[Ray], boxes: &[Aabb]) -> u32 {
    let mut n = 0;
    for b in boxes {
        for ray in rays {
            n += b.intersect_ray(ray).is_some() as u32;
        }
    }
    n
}

fn slab_count_4(packets: &[Ray4], boxes: &[Aabb]) -> u32 {
    let mut n = 0;
    for b in boxes {
        for p in packets {
            n += slab4(p, b, p.t_max4()).0.bitmask().count_ones();
        }
    }
    n
}

fn slab_count_n<const N: usize>(isa: Isa, packets: &[RayN<N>], boxes: &[Aabb]) -> u32 {
    let mut n = 0;
    for b in boxes {
        for p in packets {
            n += slab_n_isa(isa, p, b, &p.t_max).hit.count_ones();
        }
    }
    n
}

fn tri_count_scalar(pre: &[RayPre], tris: &[[Vec3A; 3]]) -> u32 {
    let mut n = 0;
    for t in tris {
        for p in pre {
            n += intersect_f32(p, t[0], t[1], t[2]).is_some() as u32;
        }
    }
    n
}

fn tri_count_4(pre: &[(RayPre4, Ray4)], tris: &[[Vec3A; 3]]) -> u32 {
    let mut n = 0;
    for t in tris {
        for (p, r) in pre {
            n += intersect_tri4(p, t[0], t[1], t[2], r.t_max4())
                .0
                .bitmask()
                .count_ones();
        }
    }
    n
}

fn tri_count_n<const N: usize>(
    isa: Isa,
    pre: &[(RayPreN<N>, RayN<N>)],
    tris: &[[Vec3A; 3]],
) -> u32 {
    let mut n = 0;
    for t in tris {
        for (p, r) in pre {
            n += intersect_tri_n_isa(isa, p, t[0], t[1], t[2], &r.t_max)
                .hit
                .count_ones();
        }
    }
    n
}

fn packets(c: &mut Criterion) {
    let (rays, boxes, tris) = fixture();
    let p4: Vec<Ray4> = rays.chunks(4).map(Ray4::from_slice).collect();
    let p8: Vec<RayN<8>> = rays.chunks(8).map(RayN::from_rays).collect();
    let p16: Vec<RayN<16>> = rays.chunks(16).map(RayN::from_rays).collect();
    let pre1: Vec<RayPre> = rays.iter().map(RayPre::new).collect();
    let pre4: Vec<(RayPre4, Ray4)> = p4.iter().map(|p| (RayPre4::new(p), *p)).collect();
    let pre8: Vec<_> = p8.iter().map(|p| (RayPreN::new(p), *p)).collect();
    let pre16: Vec<_> = p16.iter().map(|p| (RayPreN::new(p), *p)).collect();

    // Validate every variant against the scalar kernels before timing.
    let want_slab = slab_count_scalar(&rays, &boxes);
    let want_tri = tri_count_scalar(&pre1, &tris);
    assert_eq!(slab_count_4(&p4, &boxes), want_slab);
    assert_eq!(tri_count_4(&pre4, &tris), want_tri);
    for (isa, _) in wide_isas() {
        assert_eq!(slab_count_n(isa, &p8, &boxes), want_slab);
        assert_eq!(slab_count_n(isa, &p16, &boxes), want_slab);
        assert_eq!(tri_count_n(isa, &pre8, &tris), want_tri);
        assert_eq!(tri_count_n(isa, &pre16, &tris), want_tri);
    }
    eprintln!(
        "packet bench: backend {BACKEND}, detected {:?}; slab hits {want_slab}/{}, tri hits {want_tri}/{}",
        Isa::detect(),
        RAYS * PRIMS,
        RAYS * PRIMS
    );

    let mut g = c.benchmark_group("packet/slab");
    g.throughput(Throughput::Elements((RAYS * PRIMS) as u64));
    g.bench_function(BenchmarkId::from_parameter("scalar4x"), |b| {
        b.iter(|| slab_count_scalar(black_box(&rays), black_box(&boxes)))
    });
    g.bench_function(BenchmarkId::from_parameter("sse4"), |b| {
        b.iter(|| slab_count_4(black_box(&p4), black_box(&boxes)))
    });
    for (isa, name) in wide_isas() {
        g.bench_function(BenchmarkId::from_parameter(name), |b| match isa {
            Isa::Avx512 => b.iter(|| slab_count_n(isa, black_box(&p16), black_box(&boxes))),
            _ => b.iter(|| slab_count_n(isa, black_box(&p8), black_box(&boxes))),
        });
    }
    g.finish();

    let mut g = c.benchmark_group("packet/tri");
    g.throughput(Throughput::Elements((RAYS * PRIMS) as u64));
    g.bench_function(BenchmarkId::from_parameter("scalar4x"), |b| {
        b.iter(|| tri_count_scalar(black_box(&pre1), black_box(&tris)))
    });
    g.bench_function(BenchmarkId::from_parameter("sse4"), |b| {
        b.iter(|| tri_count_4(black_box(&pre4), black_box(&tris)))
    });
    for (isa, name) in wide_isas() {
        g.bench_function(BenchmarkId::from_parameter(name), |b| match isa {
            Isa::Avx512 => b.iter(|| tri_count_n(isa, black_box(&pre16), black_box(&tris))),
            _ => b.iter(|| tri_count_n(isa, black_box(&pre8), black_box(&tris))),
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(20)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    targets = packets
}
criterion_main!(benches);
