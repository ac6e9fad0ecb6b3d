//! Hard cases of the watertight kernel (docs/algorithms.md §7.2, T1–T13, H7): rays through shared
//! edges and vertices never escape; degenerate and non-finite triangles never hit.

mod common;

use common::{permute, slab_f64, PERMS};
use dynray::kernels::moller_trumbore;
use dynray::kernels::{intersect_f32, intersect_f64, RayPre, RayPre64};
use dynray::procedural::Rng;
use dynray::Frame;
use dynray::Ray;
use dynray::{Accel, BruteF32, Counters, Kernel, Reference};
use glam::Vec3A;

fn hit32(ray: &Ray, t: [Vec3A; 3]) -> Option<f32> {
    intersect_f32(&RayPre::new(ray), t[0], t[1], t[2]).map(|h| h.t)
}

fn quad() -> [[Vec3A; 3]; 2] {
    [
        [
            Vec3A::new(-5.0, -5.0, 0.0),
            Vec3A::new(5.0, -5.0, 0.0),
            Vec3A::new(5.0, 5.0, 0.0),
        ],
        [
            Vec3A::new(-5.0, -5.0, 0.0),
            Vec3A::new(5.0, 5.0, 0.0),
            Vec3A::new(-5.0, 5.0, 0.0),
        ],
    ]
}

#[test]
fn t1_quad_diagonal_ray_hits() {
    let ray = Ray::new(
        Vec3A::new(0.0, 0.0, 10.0),
        Vec3A::new(0.30458447, 0.30458447, -0.9024725),
    );
    let [a, b] = quad();
    let hits: Vec<f32> = [a, b].iter().filter_map(|t| hit32(&ray, *t)).collect();
    assert!(
        !hits.is_empty(),
        "the ray escaped through the shared diagonal"
    );
    for t in hits {
        assert!((t - 11.0807).abs() < 1e-3, "t = {t}");
    }
}

#[test]
fn t2_rays_at_the_shared_diagonal_never_escape() {
    let [a, b] = quad();
    let mut rng = Rng::new(42);
    let mut mt_escapes = 0;
    for _ in 0..100_000 {
        let s = rng.f32();
        let target = Vec3A::new(-5.0, -5.0, 0.0).lerp(Vec3A::new(5.0, 5.0, 0.0), s);
        let o = Vec3A::new(
            rng.range(-20.0, 20.0),
            rng.range(-20.0, 20.0),
            rng.range(1.0, 30.0),
        );
        let ray = Ray::new(o, target - o);
        assert!(
            hit32(&ray, a).is_some() || hit32(&ray, b).is_some(),
            "escape: {ray:?}"
        );
        if moller_trumbore(&ray, a[0], a[1], a[2]).is_none()
            && moller_trumbore(&ray, b[0], b[1], b[2]).is_none()
        {
            mt_escapes += 1;
        }
    }
    println!("Möller–Trumbore escapes on the shared diagonal: {mt_escapes} of 100000");
}

#[test]
fn t3_fan_around_an_off_origin_vertex_never_leaks() {
    let c = Vec3A::new(0.1, 0.2, 0.3);
    let mut rng = Rng::new(7);
    for n in 3..=16u32 {
        let ring: Vec<Vec3A> = (0..n)
            .map(|i| {
                let a = std::f32::consts::TAU * i as f32 / n as f32 + 0.1;
                c + Vec3A::new(a.cos(), a.sin(), 0.0)
            })
            .collect();
        let tris: Vec<[Vec3A; 3]> = (0..n as usize)
            .map(|i| [c, ring[i], ring[(i + 1) % n as usize]])
            .collect();
        for _ in 0..2_000 {
            let mut d = rng.unit_vec();
            d.z = d.z.abs().max(0.05);
            let o = c + d * rng.range(0.5, 10.0);
            let ray = Ray::new(o, c - o);
            assert!(
                tris.iter().any(|t| hit32(&ray, *t).is_some()),
                "vertex leak with n = {n}: {ray:?}"
            );
        }
    }
}

/// A subdivided icosahedron (closed, shared vertices) of radius 1 around `center`.
fn icosphere(levels: u32, center: Vec3A) -> Frame {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut v: Vec<Vec3A> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vec3A::new(x, y, z).normalize())
    .collect();
    let mut f: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..levels {
        let mut mid = std::collections::HashMap::new();
        let mut nf = Vec::new();
        for t in &f {
            let mut m = [0u32; 3];
            for k in 0..3 {
                let (a, b) = (t[k].min(t[(k + 1) % 3]), t[k].max(t[(k + 1) % 3]));
                m[k] = *mid.entry((a, b)).or_insert_with(|| {
                    v.push(((v[a as usize] + v[b as usize]) * 0.5).normalize());
                    v.len() as u32 - 1
                });
            }
            nf.extend([
                [t[0], m[0], m[2]],
                [t[1], m[1], m[0]],
                [t[2], m[2], m[1]],
                m,
            ]);
        }
        f = nf;
    }
    Frame::from_triangles(v.into_iter().map(|p| p + center).collect(), f).unwrap()
}

#[test]
fn t4_closed_icosphere_never_lets_a_ray_escape() {
    for center in [
        Vec3A::ZERO,
        Vec3A::new(3.7, -1.2, 0.4),
        Vec3A::new(1e4, 2e3, -5e3),
    ] {
        let frame = icosphere(3, center);
        let brute = BruteF32::default();
        let mut s = Counters::default();
        let mut rng = Rng::new(11);
        let mut rays = Vec::new();
        // Through every vertex and edge midpoint, and random directions.
        for (i, tri) in frame.triangles().iter().enumerate().take(400) {
            let p = tri.map(|k| frame.positions()[k as usize]);
            let o = center + rng.unit_vec() * 0.3;
            rays.push(Ray::new(o, p[0] - o));
            rays.push(Ray::new(o, (p[0] + p[1]) * 0.5 - o));
            rays.push(Ray::new(o, rng.unit_vec()));
            let _ = i;
        }
        for ray in rays {
            assert!(
                brute.intersect(&frame, &ray, &mut s).is_some(),
                "escape at {center}: {ray:?}"
            );
            assert!(
                Reference.intersect(&frame, &ray, &mut s).is_some(),
                "f64 escape: {ray:?}"
            );
        }
    }
}

#[test]
fn t5_tiny_triangle_is_hit() {
    let s = 2e-4f32;
    let tri = [
        Vec3A::ZERO,
        Vec3A::new(s, 0.0, 0.0),
        Vec3A::new(0.0, s, 0.0),
    ];
    let ray = Ray::new(Vec3A::new(s / 3.0, s / 3.0, -1.0), Vec3A::Z);
    let t = hit32(&ray, tri).expect("tiny triangle missed");
    assert!((t - 1.0).abs() < 1e-6);
}

#[test]
fn t6_huge_triangle_is_hit_on_its_plane() {
    // pbrt-v4 issue #249: a triangle spanning ±1e9 seen from 1 unit below its plane. In f32 the
    // vertices carry an absolute error of ~64 units, so only rays whose dominant axis is y (the
    // plane's normal) are well conditioned: those must hit with the plane reproduced to within
    // the f32 bound. The f64 reference hits every ray.
    let tri = [
        Vec3A::new(-1e9, 9.0, -1e9),
        Vec3A::new(1e9, 9.0, -1e9),
        Vec3A::new(0.0, 9.0, 1e9),
    ];
    let frame = Frame::from_triangles(tri.to_vec(), vec![[0, 1, 2]]).unwrap();
    let mut rng = Rng::new(3);
    let (mut worst, mut grazing_misses) = (0f32, 0);
    for _ in 0..2000 {
        let mut d = rng.unit_vec();
        d.y = d.y.abs().max(0.01);
        let ray = Ray::new(Vec3A::new(0.0, 8.0, -8.0), d);
        let r = Reference
            .intersect64(&frame, &ray)
            .expect("f64 reference missed");
        assert!((8.0 + r.t64 * d.y as f64 - 9.0).abs() < 1e-6);
        let well_conditioned = d.y >= d.x.abs() && d.y >= d.z.abs();
        match hit32(&ray, tri) {
            Some(t) => {
                assert!(t >= 0.0 && t.is_finite());
                if well_conditioned {
                    worst = worst.max((8.0 + t * d.y - 9.0).abs());
                }
            }
            None => {
                assert!(!well_conditioned, "well-conditioned ray missed: {ray:?}");
                grazing_misses += 1;
            }
        }
    }
    println!("worst |y - 9| = {worst}; f32 misses of ill-conditioned rays: {grazing_misses}");
    assert!(worst < 1e-3, "{worst}");
}

#[test]
fn t7_t8_grazing_rays_give_no_nan() {
    let tri = [Vec3A::ZERO, Vec3A::X, Vec3A::Y];
    let ray = Ray::new(Vec3A::new(-1.0, 0.25, 0.0), Vec3A::X);
    assert!(
        hit32(&ray, tri).is_none(),
        "in-plane ray must miss (det = 0)"
    );
    let ray = Ray::new(
        Vec3A::new(-1.0, 0.25, -1e-7),
        Vec3A::new(1.0, 0.0, 1e-7).normalize(),
    );
    if let Some(h) = intersect_f32(&RayPre::new(&ray), tri[0], tri[1], tri[2]) {
        assert!(h.t.is_finite() && h.u.is_finite() && h.v.is_finite());
        let p = ray.at(h.t);
        assert!(
            p.x >= -1e-4 && p.y >= -1e-4 && p.x + p.y <= 1.0 + 1e-4,
            "{p}"
        );
    }
}

#[test]
fn t9_degenerate_triangles_never_hit() {
    let degenerate = [
        [Vec3A::ZERO, Vec3A::ONE, Vec3A::splat(2.0)],
        [Vec3A::ZERO, Vec3A::ZERO, Vec3A::X],
        [Vec3A::X, Vec3A::X, Vec3A::X],
    ];
    let mut rng = Rng::new(5);
    for tri in degenerate {
        for _ in 0..20_000 {
            let o = rng.unit_vec() * 3.0;
            let target = tri[0].lerp(tri[2], rng.f32());
            let ray = Ray::new(o, target - o);
            // The raw kernels can see a tiny non-zero determinant from the rounded shear; the
            // structures skip exactly-degenerate triangles (`geom::is_degenerate`).
            assert!(dynray::kernels::is_degenerate(tri[0], tri[1], tri[2]));
            if let Some(t) = hit32(&ray, tri) {
                assert!(t.is_finite());
            }
            let frame = Frame::from_triangles(tri.to_vec(), vec![[0, 1, 2]]).unwrap();
            let mut s = Counters::default();
            assert!(Reference.intersect(&frame, &ray, &mut s).is_none());
            assert!(BruteF32::default()
                .intersect(&frame, &ray, &mut s)
                .is_none());
        }
    }
}

#[test]
fn t10_both_windings_hit_with_the_same_t() {
    let tri = [Vec3A::ZERO, Vec3A::X, Vec3A::Y];
    let rev = [tri[2], tri[1], tri[0]];
    for (o, d) in [
        (Vec3A::new(0.2, 0.2, 1.0), Vec3A::NEG_Z),
        (Vec3A::new(0.2, 0.2, -1.0), Vec3A::Z),
    ] {
        let ray = Ray::new(o, d);
        let (a, b) = (hit32(&ray, tri).unwrap(), hit32(&ray, rev).unwrap());
        assert_eq!(a, b);
        assert_eq!(a, 1.0);
    }
}

#[test]
fn t11_t_range_is_inclusive_and_negative_t_is_rejected() {
    let tri = [
        Vec3A::new(-1.0, -1.0, 0.0),
        Vec3A::new(1.0, -1.0, 0.0),
        Vec3A::new(0.0, 1.0, 0.0),
    ];
    let ray = Ray::new(Vec3A::new(0.0, 0.0, 2.0), Vec3A::NEG_Z);
    assert_eq!(
        hit32(&ray.with_range(0.0, 2.0), tri),
        Some(2.0),
        "t == t_max counts"
    );
    assert_eq!(
        hit32(&ray.with_range(2.0, 5.0), tri),
        Some(2.0),
        "t == t_min counts"
    );
    assert_eq!(hit32(&ray.with_range(0.0, 1.999), tri), None);
    let behind = Ray::new(Vec3A::new(0.0, 0.0, -2.0), Vec3A::NEG_Z);
    assert_eq!(hit32(&behind, tri), None, "negative t");
}

#[test]
fn t12_ray_through_a_shared_vertex_takes_the_f64_path_and_hits() {
    // A grid of unit quads at z = 0; the ray passes exactly through the vertex (1, 1, 0), where
    // edge functions are exactly 0.
    let mut p = Vec::new();
    for y in 0..3 {
        for x in 0..3 {
            p.push(Vec3A::new(x as f32, y as f32, 0.0));
        }
    }
    let mut tris = Vec::new();
    for y in 0..2u32 {
        for x in 0..2u32 {
            let a = y * 3 + x;
            tris.push([a, a + 1, a + 4]);
            tris.push([a, a + 4, a + 3]);
        }
    }
    let frame = Frame::from_triangles(p, tris).unwrap();
    let ray = Ray::new(Vec3A::new(1.0, 1.0, 5.0), Vec3A::NEG_Z);
    let mut s = Counters::default();
    let h = BruteF32::default()
        .intersect(&frame, &ray, &mut s)
        .expect("vertex ray escaped");
    assert_eq!(h.t, 5.0);
    // Every triangle touching the vertex is hit by the f64 reference at the same t.
    let all = Reference.all_hits(&frame, &ray);
    assert!(all.len() >= 2, "{all:?}");
    assert_eq!(h.tri, all[0].0, "tie rule: smallest index");
}

#[test]
fn t13_f32_agrees_with_f64_away_from_edges() {
    let mut rng = Rng::new(13);
    let mut checked = 0;
    for _ in 0..200_000 {
        let tri = [
            rng.unit_vec() * 2.0,
            rng.unit_vec() * 2.0,
            rng.unit_vec() * 2.0,
        ];
        let o = rng.unit_vec() * 5.0;
        let ray = Ray::new(o, rng.unit_vec() * 3.0 - o);
        let a = hit32(&ray, tri);
        let b = intersect_f64(&RayPre64::new(&ray), tri[0], tri[1], tri[2]);
        let frame = Frame::from_triangles(tri.to_vec(), vec![[0, 1, 2]]).unwrap();
        let d = dynray::verify::edge_distance(&frame, &ray, 0);
        if d.is_some_and(|d| d.abs() > 1e-4) {
            checked += 1;
            assert_eq!(a.is_some(), b.is_some(), "{tri:?} {ray:?}");
            if let (Some(a), Some(b)) = (a, b) {
                assert!(
                    (a as f64 - b.t).abs() <= 1e-5 * (1.0 + b.t),
                    "{a} vs {}",
                    b.t
                );
            }
        }
    }
    assert!(checked > 100_000);
}

#[test]
fn h7_non_finite_vertices_never_hit_and_never_panic() {
    let bad = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY];
    let mut p = vec![
        Vec3A::new(-1.0, -1.0, 0.0),
        Vec3A::new(1.0, -1.0, 0.0),
        Vec3A::new(0.0, 1.0, 0.0),
    ];
    let mut tris = vec![[0, 1, 2]];
    for (i, &b) in bad.iter().enumerate() {
        let base = p.len() as u32;
        p.extend([
            Vec3A::new(-1.0, -1.0, 1.0),
            Vec3A::new(b, 0.0, 1.0),
            Vec3A::new(0.0, 1.0, 1.0),
        ]);
        tris.push([base, base + 1, base + 2]);
        let _ = i;
    }
    let frame = Frame::from_triangles(p, tris).unwrap();
    let mut s = Counters::default();
    let mut rng = Rng::new(1);
    for _ in 0..10_000 {
        let o = Vec3A::new(rng.range(-0.5, 0.5), rng.range(-0.5, 0.5), 5.0);
        let ray = Ray::new(o, Vec3A::NEG_Z);
        for kernel in [Kernel::Watertight, Kernel::MollerTrumbore] {
            if let Some(h) = (BruteF32 { kernel }).intersect(&frame, &ray, &mut s) {
                assert_eq!(h.tri, 0, "non-finite triangle hit: {h:?}");
                assert!(h.t.is_finite());
            }
        }
        if let Some(h) = Reference.intersect(&frame, &ray, &mut s) {
            assert_eq!(h.tri, 0);
        }
    }
    // Invalid rays never hit.
    for ray in [
        Ray::new(Vec3A::new(f32::NAN, 0.0, 5.0), Vec3A::NEG_Z),
        Ray::new(Vec3A::new(0.0, 0.0, 5.0), Vec3A::ZERO),
        Ray::new(
            Vec3A::new(0.0, 0.0, 5.0),
            Vec3A::new(0.0, f32::INFINITY, -1.0),
        ),
    ] {
        assert!(BruteF32::default()
            .intersect(&frame, &ray, &mut s)
            .is_none());
        assert!(Reference.intersect(&frame, &ray, &mut s).is_none());
    }
}

#[test]
fn slab_cases_b1_to_b12() {
    use dynray::Aabb;
    let b = Aabb::new(Vec3A::ZERO, Vec3A::ONE);
    let case = |o: Vec3A, d: Vec3A| -> Vec<bool> {
        PERMS
            .iter()
            .map(|&p| {
                let bp = Aabb::new(permute(b.min, p), permute(b.max, p));
                bp.intersect_ray(&Ray::new(permute(o, p), permute(d, p)))
                    .is_some()
            })
            .collect()
    };
    let z = Vec3A::Z;
    assert!(case(Vec3A::new(0.0, 0.5, -1.0), z).iter().all(|&h| h), "B1");
    assert!(case(Vec3A::new(1.0, 0.5, -1.0), z).iter().all(|&h| h), "B2");
    assert!(
        case(Vec3A::new(1.0, 2.0, -1.0), z).iter().all(|&h| !h),
        "B3a"
    );
    assert!(
        case(Vec3A::new(0.0, 2.0, -1.0), z).iter().all(|&h| !h),
        "B3b"
    );
    assert!(
        case(Vec3A::new(0.5, 0.5, -1.0), Vec3A::new(-0.0, 0.0, 1.0))
            .iter()
            .all(|&h| h),
        "B4"
    );
    assert!(
        case(Vec3A::new(2.0, 0.5, -1.0), z).iter().all(|&h| !h),
        "B5"
    );
    for x in -1..=1 {
        for y in -1..=1 {
            for zz in -1..=1 {
                if (x, y, zz) == (0, 0, 0) {
                    continue;
                }
                let d = Vec3A::new(x as f32, y as f32, zz as f32);
                let (t0, t1) = b
                    .intersect_ray(&Ray::new(Vec3A::splat(0.5), d))
                    .expect("B6");
                assert_eq!(t0, 0.0);
                assert!(t1 > 0.0);
            }
        }
    }
    let r = Ray::new(Vec3A::splat(0.5), Vec3A::ONE).with_range(0.0, 0.1);
    assert_eq!(b.intersect_ray(&r).unwrap().1, 0.1, "B7");
    assert!(case(Vec3A::new(0.0, 0.0, -1.0), z).iter().all(|&h| h), "B8");
    assert!(
        b.intersect_ray(&Ray::new(Vec3A::splat(-1.0), Vec3A::ONE))
            .is_some(),
        "B9"
    );
    assert!(
        b.intersect_ray(&Ray::new(Vec3A::new(f32::NAN, 0.5, -1.0), z))
            .is_none(),
        "B11"
    );
    assert!(
        b.intersect_ray(&Ray::new(
            Vec3A::new(0.5, 0.5, -1.0),
            Vec3A::new(f32::NAN, 0.0, 1.0)
        ))
        .is_none(),
        "B11"
    );
}

#[test]
fn b10_slab_is_a_superset_of_the_f64_answer_on_tiny_far_boxes() {
    use dynray::Aabb;
    let mut rng = Rng::new(10);
    let mut exact_hits = 0;
    for _ in 0..200_000 {
        let c = Vec3A::new(1e4 + rng.range(0.0, 1.0), 1e4 + rng.range(0.0, 1.0), 1e4);
        let b = Aabb::new(c, c + Vec3A::splat(1e-6));
        let o = c + rng.unit_vec() * rng.range(0.5, 3.0);
        let target = b.min + (b.max - b.min) * Vec3A::new(rng.f32(), rng.f32(), rng.f32());
        let ray = Ray::new(o, target - o);
        // Exact (f64) slab test.
        if slab_f64(ray.origin, ray.dir, (0.0, f64::INFINITY), &b) {
            exact_hits += 1;
            assert!(b.intersect_ray(&ray).is_some(), "false miss: {ray:?} {b:?}");
        }
    }
    assert!(exact_hits > 100_000, "{exact_hits}");
}
