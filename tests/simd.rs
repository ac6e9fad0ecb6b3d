//! SIMD core: every lane routine against its scalar twin (bitwise), the packet slab and
//! triangle tests against the scalar kernels, the cases B1–B13 / T1–T13 of docs/algorithms.md §7,
//! and the f32 slab test as a superset of the f64 answer on tiny far boxes.

mod common;

use dynray::kernels::{intersect_f32, RayPre};
use dynray::kernels::{
    intersect_tri4, intersect_tri4_permuted, intersect_tri4_shared, scalar, slab4, slab4_signs,
    F32x4, M32x4, PermutedTri, RayPre4, SharedTri, BACKEND,
};
use dynray::procedural::Rng;
use dynray::Ray4;
use dynray::{Aabb, Ray};
use glam::Vec3A;
use rayon::prelude::*;

/// Values that break naive code, mixed into the random streams.
const SPECIAL: [f32; 16] = [
    0.0,
    -0.0,
    1.0,
    -1.0,
    f32::INFINITY,
    f32::NEG_INFINITY,
    f32::NAN,
    f32::MIN_POSITIVE,
    -f32::MIN_POSITIVE,
    1e-40,
    -1e-40,
    f32::MAX,
    f32::MIN,
    0.5,
    2.0,
    f32::EPSILON,
];

/// A random f32: special values, random bit patterns and moderate numbers.
fn wild(r: &mut Rng) -> f32 {
    match r.below(4) {
        0 => SPECIAL[r.below(SPECIAL.len() as u64) as usize],
        1 => f32::from_bits(r.next_u64() as u32),
        2 => r.range(-4.0, 4.0),
        _ => (r.below(9) as f32 - 4.0) * 0.5,
    }
}

fn same(a: f32, b: f32) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

fn same4(a: F32x4, b: scalar::F32x4) -> bool {
    a.to_array()
        .iter()
        .zip(b.to_array())
        .all(|(&x, y)| same(x, y))
}

const N: usize = 1 << 20;

#[test]
fn backend_is_reported() {
    println!("simd backend: {BACKEND}");
    assert!(["sse2", "sse4.1", "neon", "scalar"].contains(&BACKEND));
    if cfg!(feature = "force-scalar") {
        assert_eq!(BACKEND, "scalar");
    }
}

#[test]
fn lane_ops_match_scalar_twin() {
    let bad: usize = (0..64u64)
        .into_par_iter()
        .map(|chunk| {
            let mut r = Rng::new(0x51d_0000 + chunk);
            let mut bad = 0;
            for _ in 0..N / 64 / 4 {
                let a: [f32; 4] = std::array::from_fn(|_| wild(&mut r));
                let b: [f32; 4] = std::array::from_fn(|_| wild(&mut r));
                let m: [bool; 4] = std::array::from_fn(|_| r.below(2) == 1);
                let (x, y) = (F32x4::from_array(a), F32x4::from_array(b));
                let (xs, ys) = (scalar::F32x4::from_array(a), scalar::F32x4::from_array(b));
                let (mm, ms) = (M32x4::from_array(m), scalar::M32x4::from_array(m));
                let ok = same4(x + y, xs + ys)
                    && same4(x - y, xs - ys)
                    && same4(x * y, xs * ys)
                    && same4(x / y, xs / ys)
                    && same4(x.min(y), xs.min(ys))
                    && same4(x.max(y), xs.max(ys))
                    && same4(x.abs(), xs.abs())
                    && same4(-x, -xs)
                    && same4(F32x4::select(mm, x, y), scalar::F32x4::select(ms, xs, ys))
                    && same(x.hmin(), xs.hmin())
                    && same(x.hmax(), xs.hmax())
                    && x.to_array().iter().zip(a).all(|(p, q)| same(*p, q))
                    && (0..4).all(|i| same(x.lane(i), a[i]))
                    && x.cmplt(y).to_array() == xs.cmplt(ys).to_array()
                    && x.cmple(y).to_array() == xs.cmple(ys).to_array()
                    && x.cmpgt(y).to_array() == xs.cmpgt(ys).to_array()
                    && x.cmpge(y).to_array() == xs.cmpge(ys).to_array()
                    && x.cmpeq(y).to_array() == xs.cmpeq(ys).to_array()
                    && x.cmpne(y).to_array() == xs.cmpne(ys).to_array()
                    && x.is_finite().to_array() == xs.is_finite().to_array()
                    && x.sign_mask().to_array() == xs.sign_mask().to_array()
                    && x.trunc_i32() == xs.trunc_i32()
                    && same4(
                        F32x4::from_vec3a(Vec3A::new(a[0], a[1], a[2])),
                        scalar::F32x4::from_vec3a(Vec3A::new(a[0], a[1], a[2])),
                    );
                // Masks.
                let n: [bool; 4] = std::array::from_fn(|_| r.below(2) == 1);
                let (nm, ns) = (M32x4::from_array(n), scalar::M32x4::from_array(n));
                let mok = (mm & nm).to_array() == (ms & ns).to_array()
                    && (mm | nm).to_array() == (ms | ns).to_array()
                    && (mm ^ nm).to_array() == (ms ^ ns).to_array()
                    && (!mm).to_array() == (!ms).to_array()
                    && mm.andnot(nm).to_array() == ms.andnot(ns).to_array()
                    && mm.bitmask() == ms.bitmask()
                    && mm.any() == ms.any()
                    && mm.all() == ms.all()
                    && mm.none() == ms.none()
                    && mm.to_array() == m
                    && (0..4).all(|i| mm.lane(i) == m[i])
                    && M32x4::splat(m[0]).to_array() == [m[0]; 4]
                    && {
                        // Any u32: the low four bits, high bits ignored.
                        let bits = r.next_u64() as u32;
                        M32x4::from_bits(bits).to_array()
                            == scalar::M32x4::from_bits(bits).to_array()
                            && M32x4::from_bits(bits).bitmask() == bits & 0xF
                    };
                if !(ok && mok) {
                    bad += 1;
                }
            }
            bad
        })
        .sum();
    assert_eq!(bad, 0, "lane ops differ from the scalar twin");
}

#[test]
fn trunc_i32_rule_at_the_edges() {
    let two31 = 2_147_483_648.0f32;
    let x = F32x4::new(-0.99, 4095.999, two31, -two31);
    assert_eq!(x.trunc_i32(), [0, 4095, i32::MIN, i32::MIN]);
    let y = F32x4::new(f32::NAN, f32::INFINITY, two31 - 128.0, -(two31 - 128.0));
    assert_eq!(
        y.trunc_i32(),
        [i32::MIN, i32::MIN, 2_147_483_520, -2_147_483_520]
    );
    assert_eq!(
        scalar::F32x4::from_array(y.to_array()).trunc_i32(),
        y.trunc_i32()
    );
    assert_eq!(
        F32x4::from_vec3a(Vec3A::new(1.0, 2.0, 3.0)).to_array(),
        [1.0, 2.0, 3.0, 0.0]
    );
}

#[test]
fn min_max_semantics_documented() {
    let nan = F32x4::splat(f32::NAN);
    let one = F32x4::splat(1.0);
    // NaN in either operand returns the second operand.
    assert_eq!(nan.min(one).lane(0), 1.0);
    assert!(one.min(nan).lane(0).is_nan());
    assert_eq!(nan.max(one).lane(0), 1.0);
    assert!(one.max(nan).lane(0).is_nan());
    // Equal zeros return the second operand.
    let (p, n) = (F32x4::splat(0.0), F32x4::splat(-0.0));
    assert!(p.min(n).lane(0).is_sign_negative());
    assert!(n.min(p).lane(0).is_sign_positive());
    assert!(p.max(n).lane(0).is_sign_negative());
    let v = F32x4::new(3.0, -1.0, 7.0, 2.0);
    assert_eq!((v.hmin(), v.hmax()), (-1.0, 7.0));
    assert_eq!(F32x4::splat(-2.5).abs().lane(3), 2.5);
}

// ---------------------------------------------------------------------------------------------
// Slab test

/// A random ray with adversarial components: zero direction components (±0), origins on the
/// unit box's planes, specials.
fn adversarial_ray(r: &mut Rng) -> Ray {
    let coord = |r: &mut Rng| match r.below(6) {
        0 => 0.0,
        1 => 1.0,
        2 => wild(r),
        _ => r.range(-3.0, 4.0),
    };
    let dcomp = |r: &mut Rng| match r.below(6) {
        0 => 0.0,
        1 => -0.0,
        2 => wild(r),
        _ => r.range(-1.0, 1.0),
    };
    let o = Vec3A::new(coord(r), coord(r), coord(r));
    let d = Vec3A::new(dcomp(r), dcomp(r), dcomp(r));
    let t_min = if r.below(4) == 0 {
        r.range(0.0, 2.0)
    } else {
        0.0
    };
    let t_max = match r.below(4) {
        0 => r.range(0.0, 3.0),
        1 => f32::MAX,
        _ => f32::INFINITY,
    };
    Ray {
        origin: o,
        dir: d,
        t_min,
        t_max,
    }
}

fn random_box(r: &mut Rng) -> Aabb {
    match r.below(5) {
        0 => Aabb::new(Vec3A::ZERO, Vec3A::ONE),
        1 => {
            // Zero-width on some axis.
            let mut lo = Vec3A::new(r.range(-1.0, 1.0), r.range(-1.0, 1.0), r.range(-1.0, 1.0));
            let mut hi = lo + Vec3A::new(r.range(0.0, 2.0), r.range(0.0, 2.0), r.range(0.0, 2.0));
            let a = r.below(3) as usize;
            hi[a] = lo[a];
            if r.below(2) == 0 {
                lo[a] = 0.0;
                hi[a] = 0.0;
            }
            Aabb::new(lo, hi)
        }
        2 => {
            let a = Vec3A::new(wild(r), wild(r), wild(r));
            let b = Vec3A::new(wild(r), wild(r), wild(r));
            Aabb::new(a.min(b), a.max(b))
        }
        _ => {
            let lo = Vec3A::new(r.range(-2.0, 2.0), r.range(-2.0, 2.0), r.range(-2.0, 2.0));
            Aabb::new(
                lo,
                lo + Vec3A::new(r.range(0.0, 2.0), r.range(0.0, 2.0), r.range(0.0, 2.0)),
            )
        }
    }
}

/// Compares slab4 lane by lane with the scalar `Aabb::intersect_ray`; returns mismatches.
fn check_slab(rays: &[Ray; 4], b: &Aabb, t_max: [f32; 4]) -> usize {
    let r4 = Ray4::from_rays(rays);
    let (hit, t0, t1) = slab4(&r4, b, F32x4::from_array(t_max));
    let mut bad = 0;
    for i in 0..4 {
        let want = if rays[i].is_valid() {
            b.intersect_ray(&rays[i].with_range(rays[i].t_min, t_max[i]))
        } else {
            None
        };
        match want {
            Some((w0, w1)) => {
                if !(hit.lane(i) && t0.lane(i) == w0 && t1.lane(i) == w1) {
                    bad += 1;
                }
            }
            None => bad += hit.lane(i) as usize,
        }
    }
    bad
}

#[test]
fn slab4_matches_scalar_on_random_and_adversarial() {
    let bad: usize = (0..64u64)
        .into_par_iter()
        .map(|chunk| {
            let mut r = Rng::new(0xb0c5 + chunk);
            let mut bad = 0;
            for _ in 0..N / 64 / 4 {
                let rays: [Ray; 4] = std::array::from_fn(|_| adversarial_ray(&mut r));
                let b = random_box(&mut r);
                let t_max = rays.map(|ray| {
                    if r.below(3) == 0 {
                        r.range(0.0, 5.0)
                    } else {
                        ray.t_max
                    }
                });
                bad += check_slab(&rays, &b, t_max);
            }
            bad
        })
        .sum();
    assert_eq!(bad, 0);
}

#[test]
fn slab4_signs_matches_slab4_for_common_sign_packets() {
    let bad: usize = (0..32u64)
        .into_par_iter()
        .map(|chunk| {
            let mut r = Rng::new(0x5165 + chunk);
            let mut bad = 0;
            for _ in 0..N / 32 / 4 {
                let sign: [f32; 3] =
                    std::array::from_fn(|_| if r.below(2) == 0 { 1.0 } else { -1.0 });
                let rays: [Ray; 4] = std::array::from_fn(|_| {
                    let mut ray = adversarial_ray(&mut r);
                    for (a, s) in sign.iter().enumerate() {
                        // Same sign of 1/d on every lane (±0 keep the sign).
                        let x = ray.dir[a].abs();
                        ray.dir[a] = if x.is_nan() { 0.5 } else { x } * s;
                    }
                    ray
                });
                let b = random_box(&mut r);
                let r4 = Ray4::from_rays(&rays);
                let Some(signs) = r4.common_signs() else {
                    continue;
                };
                let tm = r4.t_max4();
                let (h0, a0, b0) = slab4(&r4, &b, tm);
                let (h1, a1, b1) = slab4_signs(&r4, &b, tm, &signs);
                for i in 0..4 {
                    let same_hit = h0.lane(i) == h1.lane(i);
                    let same_t =
                        !h0.lane(i) || (a0.lane(i) == a1.lane(i) && b0.lane(i) == b1.lane(i));
                    if !(same_hit && same_t) {
                        bad += 1;
                    }
                }
            }
            bad
        })
        .sum();
    assert_eq!(bad, 0);
}

fn unit() -> Aabb {
    Aabb::new(Vec3A::ZERO, Vec3A::ONE)
}

/// slab4 of one ray (in lane `lane`, other lanes distinct dummies), checked against the scalar.
fn slab1(o: Vec3A, d: Vec3A, t_max: f32, b: &Aabb) -> Option<(f32, f32)> {
    let ray = Ray::new(o, d).with_range(0.0, t_max);
    let mut out = None;
    for lane in 0..4 {
        let mut rays = [Ray::new(Vec3A::splat(9.0), Vec3A::X); 4];
        rays[lane] = ray;
        assert_eq!(check_slab(&rays, b, rays.map(|r| r.t_max)), 0);
        let r4 = Ray4::from_rays(&rays);
        let (h, t0, t1) = slab4(&r4, b, r4.t_max4());
        out = h.lane(lane).then(|| (t0.lane(lane), t1.lane(lane)));
    }
    out
}

use common::{permute, PERMS};

#[test]
fn slab_cases_b1_to_b13() {
    let b = unit();
    let all_orders = |o: Vec3A, d: Vec3A| -> Vec<bool> {
        PERMS
            .iter()
            .map(|&p| slab1(permute(o, p), permute(d, p), f32::INFINITY, &b).is_some())
            .collect()
    };
    // B1, B2: on the min / max x plane with d_x = 0: hit, for every axis order.
    let b1 = slab1(Vec3A::new(0.0, 0.5, -1.0), Vec3A::Z, f32::INFINITY, &b);
    assert!(matches!(b1, Some((t0, t1)) if t0 == 1.0 && t1 >= 2.0));
    assert!(all_orders(Vec3A::new(0.0, 0.5, -1.0), Vec3A::Z)
        .iter()
        .all(|&h| h));
    assert!(all_orders(Vec3A::new(1.0, 0.5, -1.0), Vec3A::Z)
        .iter()
        .all(|&h| h));
    // B3: on an x plane but outside in y: miss in all orders.
    assert!(all_orders(Vec3A::new(1.0, 2.0, -1.0), Vec3A::Z)
        .iter()
        .all(|&h| !h));
    assert!(all_orders(Vec3A::new(0.0, 2.0, -1.0), Vec3A::Z)
        .iter()
        .all(|&h| !h));
    // B4: signed zero.
    assert!(slab1(
        Vec3A::new(0.5, 0.5, -1.0),
        Vec3A::new(-0.0, 0.0, 1.0),
        f32::INFINITY,
        &b
    )
    .is_some());
    assert!(
        all_orders(Vec3A::new(0.0, 0.5, -1.0), Vec3A::new(-0.0, -0.0, 1.0))
            .iter()
            .all(|&h| h)
    );
    // B5: outside the slab with d_x = 0.
    assert!(slab1(Vec3A::new(2.0, 0.5, -1.0), Vec3A::Z, f32::INFINITY, &b).is_none());
    // B6: from inside, all 26 directions.
    for x in -1..=1 {
        for y in -1..=1 {
            for z in -1..=1 {
                if (x, y, z) == (0, 0, 0) {
                    continue;
                }
                let d = Vec3A::new(x as f32, y as f32, z as f32);
                let h = slab1(Vec3A::splat(0.5), d, f32::INFINITY, &b);
                assert!(matches!(h, Some((t0, t1)) if t0 == 0.0 && t1 > 0.0), "{d}");
            }
        }
    }
    // B7: clipped by t_max.
    assert_eq!(
        slab1(Vec3A::splat(0.5), Vec3A::ONE, 0.1, &b),
        Some((0.0, 0.1))
    );
    // B8: touches the edge x = 0, y = 0.
    assert!(slab1(Vec3A::new(0.0, 0.0, -1.0), Vec3A::Z, f32::INFINITY, &b).is_some());
    // B9: through the corner (0,0,0) exactly, and just past it.
    assert!(slab1(Vec3A::splat(-1.0), Vec3A::ONE, f32::INFINITY, &b).is_some());
    let c = slab1(
        Vec3A::new(-1.0, -1.0, -1.0),
        Vec3A::new(1.0, 1.0, 1.0),
        f32::INFINITY,
        &b,
    );
    assert!(matches!(c, Some((t0, _)) if t0 == 1.0));
    assert!(slab1(
        Vec3A::new(-1.0, -1.001, -1.0),
        Vec3A::new(1.0, 0.0, 1.0),
        f32::INFINITY,
        &b
    )
    .is_none());
    // B11: NaN in origin or direction: miss, no panic.
    assert!(slab1(Vec3A::new(f32::NAN, 0.5, -1.0), Vec3A::Z, f32::INFINITY, &b).is_none());
    assert!(slab1(
        Vec3A::new(0.5, 0.5, -1.0),
        Vec3A::new(f32::NAN, 0.0, 1.0),
        f32::INFINITY,
        &b
    )
    .is_none());
    // B12: zero direction: inactive lane, miss.
    assert!(slab1(Vec3A::splat(0.5), Vec3A::ZERO, f32::INFINITY, &b).is_none());
    // B13 (SIMD vs scalar masks) is checked inside `slab1` and by the random test.
}

/// Exact-enough f64 slab test over `[t_min, t_max]` (inclusive).
fn slab_f64(ray: &Ray, b: &Aabb) -> bool {
    let range = (ray.t_min as f64, ray.t_max as f64);
    common::slab_f64(ray.origin, ray.dir, range, b)
}

#[test]
fn b10_f32_slab_is_superset_of_f64_on_tiny_far_boxes() {
    let (missed, exact_hits): (usize, usize) = (0..32u64)
        .into_par_iter()
        .map(|chunk| {
            let mut r = Rng::new(0xb10 + chunk);
            let (mut missed, mut hits) = (0, 0);
            for _ in 0..N / 32 / 4 {
                let c = Vec3A::new(r.range(-1e4, 1e4), r.range(-1e4, 1e4), r.range(-1e4, 1e4));
                // At 1e4 the f32 spacing is 9.8e-4, so a 1e-6 wide box rounds to a point / flat
                // box; every other box is a few ulps wide instead.
                let w = if r.below(2) == 0 {
                    Vec3A::new(1e-6, r.range(0.0, 2e-6), 1e-6)
                } else {
                    Vec3A::new(r.range(0.0, 4e-3), r.range(0.0, 4e-3), r.range(0.0, 4e-3))
                };
                let b = Aabb::new(c, c + w);
                let rays: [Ray; 4] = std::array::from_fn(|_| {
                    let o = c + r.unit_vec() * r.range(1.0, 1e3);
                    // Aim at a random point of the box (rounded), so about half the rays hit.
                    let target = b.min + (b.max - b.min) * Vec3A::new(r.f32(), r.f32(), r.f32());
                    let jitter = r.unit_vec() * 1e-6 * r.f32();
                    Ray::new(o, target - o + jitter)
                });
                let r4 = Ray4::from_rays(&rays);
                let (h, _, _) = slab4(&r4, &b, r4.t_max4());
                for (i, ray) in rays.iter().enumerate() {
                    if slab_f64(ray, &b) {
                        hits += 1;
                        missed += !h.lane(i) as usize;
                    }
                }
            }
            (missed, hits)
        })
        .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
    println!("B10: {exact_hits} exact hits, {missed} f32 false misses");
    assert!(exact_hits > N / 8);
    assert_eq!(missed, 0);
}

// ---------------------------------------------------------------------------------------------
// Triangle test

fn check_tri(rays: &[Ray; 4], v: [Vec3A; 3], t_max: [f32; 4]) -> usize {
    let r4 = Ray4::from_rays(rays);
    let pre = RayPre4::new(&r4);
    let (hit, t, u, w) = intersect_tri4(&pre, v[0], v[1], v[2], F32x4::from_array(t_max));
    let mut bad = 0;
    // The hoisted-permutation variant gives the same bits whenever the packet is uniform.
    if let Some(q) = pre.permutation() {
        let (h2, t2, u2, w2) =
            intersect_tri4_permuted(&pre, &PermutedTri::new(&v, q), F32x4::from_array(t_max));
        for i in 0..4 {
            let same = h2.lane(i) == hit.lane(i)
                && (!hit.lane(i)
                    || (t2.lane(i).to_bits() == t.lane(i).to_bits()
                        && u2.lane(i).to_bits() == u.lane(i).to_bits()
                        && w2.lane(i).to_bits() == w.lane(i).to_bits()));
            bad += !same as usize;
        }
    }
    for i in 0..4 {
        let want = if rays[i].is_valid() {
            let p = RayPre {
                t_max: t_max[i],
                ..RayPre::new(&rays[i])
            };
            intersect_f32(&p, v[0], v[1], v[2])
        } else {
            None
        };
        match want {
            Some(h) => {
                let ok = hit.lane(i)
                    && h.t.to_bits() == t.lane(i).to_bits()
                    && h.u.to_bits() == u.lane(i).to_bits()
                    && h.v.to_bits() == w.lane(i).to_bits();
                bad += !ok as usize;
            }
            None => bad += hit.lane(i) as usize,
        }
    }
    bad
}

/// Random triangles and rays, many aimed at vertices and edges (exact zeros → f64 fallback),
/// on integer grids, with mixed dominant axes across lanes, and with specials.
fn random_tri_case(r: &mut Rng) -> ([Ray; 4], [Vec3A; 3]) {
    let grid = r.below(3) == 0;
    let pt = |r: &mut Rng| {
        if grid {
            Vec3A::new(
                r.below(5) as f32 - 2.0,
                r.below(5) as f32 - 2.0,
                r.below(5) as f32 - 2.0,
            )
        } else {
            Vec3A::new(r.range(-2.0, 2.0), r.range(-2.0, 2.0), r.range(-2.0, 2.0))
        }
    };
    let mut v = [pt(r), pt(r), pt(r)];
    if r.below(20) == 0 {
        v[r.below(3) as usize][r.below(3) as usize] = wild(r);
    }
    if r.below(20) == 0 {
        v[2] = v[1]; // degenerate
    }
    let same_axis = r.below(2) == 0;
    let base = r.unit_vec();
    let rays = std::array::from_fn(|_| {
        let o = if grid {
            Vec3A::new(r.below(7) as f32 - 3.0, r.below(7) as f32 - 3.0, 4.0)
        } else {
            pt(r) + r.unit_vec() * 3.0
        };
        let target = match r.below(4) {
            0 => v[r.below(3) as usize],
            1 => {
                let (i, j) = (r.below(3) as usize, r.below(3) as usize);
                v[i].lerp(v[j], r.f32())
            }
            2 => (v[0] + v[1] + v[2]) / 3.0 + r.unit_vec() * r.f32(),
            _ => pt(r),
        };
        let mut d = target - o;
        if same_axis && r.below(2) == 0 {
            d = base * d.length();
        }
        if r.below(30) == 0 {
            d[r.below(3) as usize] = wild(r);
        }
        let t_max = if r.below(4) == 0 {
            r.range(0.0, 2.0)
        } else {
            f32::INFINITY
        };
        Ray::new(o, d).with_range(if r.below(8) == 0 { 0.5 } else { 0.0 }, t_max)
    });
    (rays, v)
}

/// The lane-parallel `RayPre4` set-up (axis choice, winding swap, three divisions) against the
/// scalar `RayPre::new` of each active lane, field by field and bit for bit, on random and
/// adversarial rays (ties in |d|, zero and signed-zero components, mixed packets).
#[test]
fn raypre4_setup_matches_scalar_per_lane() {
    let mut r = Rng::new(0x9a3);
    let ties = [
        Vec3A::new(1.0, 1.0, 1.0),
        Vec3A::new(-1.0, 1.0, -1.0),
        Vec3A::new(0.0, -2.0, 2.0),
        Vec3A::new(-0.0, 0.0, -3.0),
        Vec3A::new(3.0, -3.0, 0.5),
    ];
    let (mut checked, mut mixed) = (0usize, 0usize);
    for case in 0..20_000 {
        let rays: [Ray; 4] = std::array::from_fn(|i| {
            if case % 3 == 0 && r.below(2) == 0 {
                Ray::new(Vec3A::new(0.5, -1.0, 2.0), ties[(case + i) % ties.len()])
            } else {
                adversarial_ray(&mut r)
            }
        });
        let r4 = Ray4::from_rays(&rays);
        let pre = RayPre4::new(&r4);
        mixed += !pre.is_uniform() as usize;
        for (i, ray) in rays.iter().enumerate().filter(|(_, x)| x.is_valid()) {
            let (want, got) = (RayPre::new(ray), pre.lane(i));
            let bits = |p: &RayPre| {
                (
                    [p.kx, p.ky, p.kz],
                    [p.org.x, p.org.y, p.org.z, p.sx, p.sy, p.sz, p.t_min].map(f32::to_bits),
                )
            };
            assert_eq!(bits(&want), bits(&got), "lane {i} of {rays:?}");
            checked += 1;
        }
    }
    println!("raypre4: {checked} lanes checked, {mixed} mixed-axis packets");
    assert!(checked > 50_000 && mixed > 100);
}

/// `RayPre4::from_dirs` (SoA transpose and validity lane-parallel, `simd::dirs_soa`) equals the
/// set-up from four `Ray`s of the same origin: same active lanes, same bits per lane.
#[test]
fn raypre4_from_dirs_matches_rays() {
    let mut r = Rng::new(0x51d);
    for case in 0..20_000 {
        let o = Vec3A::new(r.range(-5.0, 5.0), r.range(-5.0, 5.0), r.range(-5.0, 5.0));
        let dirs: [Vec3A; 4] = std::array::from_fn(|_| adversarial_ray(&mut r).dir);
        let lanes = 1 + case % 4;
        let pre = RayPre4::from_dirs(o, &dirs, lanes);
        let rays: Vec<Ray> = dirs[..lanes].iter().map(|&d| Ray::new(o, d)).collect();
        let want = RayPre4::new(&Ray4::from_slice(&rays));
        let (_, valid) = dynray::kernels::dirs_soa(&dirs);
        for (i, ray) in rays.iter().enumerate() {
            assert_eq!(valid.lane(i), ray.is_valid(), "{:?}", ray.dir);
            if !ray.is_valid() {
                continue;
            }
            let (a, b) = (pre.lane(i), want.lane(i));
            assert_eq!([a.kx, a.ky, a.kz], [b.kx, b.ky, b.kz]);
            assert_eq!(
                [a.sx, a.sy, a.sz, a.org.x, a.org.y, a.org.z].map(f32::to_bits),
                [b.sx, b.sy, b.sz, b.org.x, b.org.y, b.org.z].map(f32::to_bits)
            );
        }
        // Inactive lanes never hit.
        let tri = [
            Vec3A::new(-1e9, -1e9, 0.0),
            Vec3A::new(1e9, -1e9, 0.0),
            Vec3A::new(0.0, 1e9, 0.0),
        ];
        let (h, _, _, _) =
            intersect_tri4(&pre, tri[0], tri[1], tri[2], F32x4::splat(f32::INFINITY));
        assert_eq!(h.bitmask() >> lanes, 0);
    }
}

/// A triangle taken relative to one group's origin once ([`SharedTri`]) gives every other
/// group of the same origin and permutation the bits of [`intersect_tri4_permuted`].
#[test]
fn shared_triangle_matches_per_group_test() {
    let mut r = Rng::new(0x5a7ed);
    let (mut groups, mut hits) = (0usize, 0usize);
    for case in 0..20_000 {
        let o = Vec3A::new(r.range(-5.0, 5.0), r.range(-5.0, 5.0), r.range(-5.0, 5.0));
        // A coherent bundle (one permutation for all lanes), sometimes with edge-on triangles.
        let axis = Vec3A::new(r.range(-1.0, 1.0), r.range(-1.0, 1.0), r.range(-1.0, 1.0));
        let pres: Vec<RayPre4> = (0..4)
            .map(|g| {
                let dirs: [Vec3A; 4] = std::array::from_fn(|_| {
                    axis + Vec3A::new(r.range(-0.2, 0.2), r.range(-0.2, 0.2), r.range(-0.2, 0.2))
                });
                RayPre4::from_dirs(o, &dirs, 1 + (case + g) % 4)
            })
            .collect();
        let Some(q) = pres[0].permutation() else {
            continue;
        };
        let c = o + axis * r.range(0.5, 20.0);
        let v: [Vec3A; 3] = std::array::from_fn(|_| c + r.unit_vec() * r.range(0.01, 3.0));
        let pt = PermutedTri::new(&v, q);
        let shared = SharedTri::new(&pres[0], &pt);
        let t_max = F32x4::splat(if case % 3 == 0 { 10.0 } else { f32::INFINITY });
        for pre in pres.iter().filter(|p| p.permutation() == Some(q)) {
            let (h, t, u, w) = intersect_tri4_permuted(pre, &pt, t_max);
            let (h2, t2, u2, w2) = intersect_tri4_shared(pre, &shared, t_max);
            assert_eq!(h.bitmask(), h2.bitmask());
            for i in (0..4).filter(|&i| h.lane(i)) {
                assert_eq!(
                    [t, u, w].map(|x| x.lane(i).to_bits()),
                    [t2, u2, w2].map(|x| x.lane(i).to_bits())
                );
            }
            groups += 1;
            hits += h.bitmask().count_ones() as usize;
        }
    }
    assert!(
        groups > 40_000 && hits > 5_000,
        "{groups} groups, {hits} hits"
    );
}

#[test]
fn tri4_matches_scalar_bit_for_bit() {
    let (bad, hits, fallbacks, mixed): (usize, usize, usize, usize) = (0..64u64)
        .into_par_iter()
        .map(|chunk| {
            let mut r = Rng::new(0x7e1 + chunk);
            let (mut bad, mut hits, mut fb, mut mixed) = (0, 0, 0, 0);
            for _ in 0..N / 64 / 4 {
                let (rays, v) = random_tri_case(&mut r);
                let t_max = rays.map(|x| x.t_max);
                bad += check_tri(&rays, v, t_max);
                let r4 = Ray4::from_rays(&rays);
                mixed += !RayPre4::new(&r4).is_uniform() as usize;
                for ray in rays.iter().filter(|x| x.is_valid()) {
                    let p = RayPre::new(ray);
                    hits += intersect_f32(&p, v[0], v[1], v[2]).is_some() as usize;
                    fb += zero_edge(&p, v) as usize;
                }
            }
            (bad, hits, fb, mixed)
        })
        .reduce(
            || (0, 0, 0, 0),
            |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2, a.3 + b.3),
        );
    println!(
        "tri4: {N} lanes, {hits} hits, {fallbacks} f64-fallback lanes, {mixed} mixed-axis packets"
    );
    assert!(hits > N / 10 && fallbacks > N / 100 && mixed > N / 100);
    assert_eq!(bad, 0);
}

/// True when the f32 edge functions of the scalar kernel have an exact zero (fallback taken).
fn zero_edge(p: &RayPre, v: [Vec3A; 3]) -> bool {
    let s = |q: Vec3A| {
        let a = q - p.org;
        (a[p.kx] - p.sx * a[p.kz], a[p.ky] - p.sy * a[p.kz])
    };
    let ((ax, ay), (bx, by), (cx, cy)) = (s(v[0]), s(v[1]), s(v[2]));
    cx * by - cy * bx == 0.0 || ax * cy - ay * cx == 0.0 || bx * ay - by * ax == 0.0
}

/// One ray through the 4-lane kernel (in every lane position), checked against the scalar.
fn tri1(ray: Ray, v: [Vec3A; 3]) -> Option<f32> {
    let mut out = None;
    for lane in 0..4 {
        let mut rays = [Ray::new(Vec3A::new(9.0, -9.0, 3.0), Vec3A::new(0.3, 1.0, -0.2)); 4];
        rays[lane] = ray;
        assert_eq!(check_tri(&rays, v, rays.map(|r| r.t_max)), 0);
        let r4 = Ray4::from_rays(&rays);
        let (h, t, _, _) = intersect_tri4(&RayPre4::new(&r4), v[0], v[1], v[2], r4.t_max4());
        out = h.lane(lane).then(|| t.lane(lane));
    }
    out
}

#[test]
fn tri_cases_t1_to_t13() {
    let q0 = [
        Vec3A::new(-5.0, -5.0, 0.0),
        Vec3A::new(5.0, -5.0, 0.0),
        Vec3A::new(5.0, 5.0, 0.0),
    ];
    let q1 = [
        Vec3A::new(-5.0, -5.0, 0.0),
        Vec3A::new(5.0, 5.0, 0.0),
        Vec3A::new(-5.0, 5.0, 0.0),
    ];
    // T1
    let r = Ray::new(
        Vec3A::new(0.0, 0.0, 10.0),
        Vec3A::new(0.30458447, 0.30458447, -0.9024725),
    );
    let t = tri1(r, q0).or(tri1(r, q1));
    assert!(matches!(t, Some(t) if (t - 11.0807).abs() < 1e-3));
    // T2: rays aimed at the shared diagonal always hit one of the two.
    let mut rng = Rng::new(2);
    for _ in 0..2000 {
        let o = Vec3A::new(
            rng.range(-5.0, 5.0),
            rng.range(-5.0, 5.0),
            rng.range(1.0, 10.0),
        );
        let target = q0[0].lerp(q0[2], rng.f32());
        let r = Ray::new(o, target - o);
        assert!(tri1(r, q0).is_some() || tri1(r, q1).is_some());
    }
    // T3: fan around an off-origin vertex.
    let c = Vec3A::new(0.1, 0.2, 0.3);
    for n in 3..=16 {
        let ring: Vec<Vec3A> = (0..n)
            .map(|i| {
                let a = i as f32 / n as f32 * std::f32::consts::TAU;
                c + Vec3A::new(a.cos(), a.sin(), 0.0)
            })
            .collect();
        for _ in 0..20 {
            let mut d = rng.unit_vec();
            d.z = -d.z.abs() - 0.1;
            let o = c - d * 3.0;
            let r = Ray::new(o, c - o);
            assert!(
                (0..n).any(|i| tri1(r, [c, ring[i], ring[(i + 1) % n]]).is_some()),
                "fan {n}"
            );
        }
    }
    // T5: tiny triangle.
    let s = 2e-4f32;
    let tiny = [
        Vec3A::ZERO,
        Vec3A::new(s, 0.0, 0.0),
        Vec3A::new(0.0, s, 0.0),
    ];
    let t = tri1(Ray::new(Vec3A::new(s / 3.0, s / 3.0, -1.0), Vec3A::Z), tiny);
    assert!(matches!(t, Some(t) if (t - 1.0).abs() < 1e-6));
    // T6: huge triangle.
    let huge = [
        Vec3A::new(-1e9, 9.0, -1e9),
        Vec3A::new(1e9, 9.0, -1e9),
        Vec3A::new(0.0, 9.0, 1e9),
    ];
    let t = tri1(Ray::new(Vec3A::new(0.0, 8.0, -8.0), Vec3A::Y), huge);
    assert!(matches!(t, Some(t) if (t - 1.0).abs() < 1e-5));
    // T7: in-plane grazing: miss.
    let tri = [Vec3A::ZERO, Vec3A::X, Vec3A::Y];
    assert!(tri1(Ray::new(Vec3A::new(-1.0, 0.25, 0.0), Vec3A::X), tri).is_none());
    // T8: near-grazing: finite if hit.
    let r = Ray::new(
        Vec3A::new(-1.0, 0.25, -1e-7),
        Vec3A::new(1.0, 0.0, 1e-7).normalize(),
    );
    if let Some(t) = tri1(r, tri) {
        assert!(t.is_finite());
    }
    // T9: degenerate triangles never hit.
    let deg = [Vec3A::ZERO, Vec3A::ONE, Vec3A::splat(2.0)];
    assert!(tri1(
        Ray::new(Vec3A::new(1.0, 1.0, 5.0), Vec3A::new(0.0, 0.0, -1.0)),
        deg
    )
    .is_none());
    let deg2 = [Vec3A::ZERO, Vec3A::ZERO, Vec3A::X];
    assert!(tri1(
        Ray::new(Vec3A::new(0.5, 0.0, 5.0), Vec3A::new(0.0, 0.0, -1.0)),
        deg2
    )
    .is_none());
    // T10: two-sided, same t from both windings.
    let up = Ray::new(Vec3A::new(0.25, 0.25, -1.0), Vec3A::Z);
    let rev = [tri[0], tri[2], tri[1]];
    assert_eq!(tri1(up, tri), tri1(up, rev));
    assert!(tri1(up, tri).is_some());
    let down = Ray::new(Vec3A::new(0.25, 0.25, 1.0), -Vec3A::Z);
    assert_eq!(tri1(down, tri), Some(1.0));
    // T11: hit exactly at t_max counts; behind the origin does not.
    assert_eq!(tri1(up.with_range(0.0, 1.0), tri), Some(1.0));
    assert!(tri1(up.with_range(0.0, 0.999), tri).is_none());
    assert!(tri1(Ray::new(Vec3A::new(0.25, 0.25, 1.0), Vec3A::Z), tri).is_none());
    // T12: through a shared grid vertex: fallback taken, at least one hit.
    let r = Ray::new(Vec3A::new(1.0, 1.0, 5.0), Vec3A::new(0.0, 0.0, -1.0));
    let mut hits = 0;
    for i in 0..2 {
        for j in 0..2 {
            let (x, y) = (i as f32, j as f32);
            let a = Vec3A::new(x, y, 0.0);
            let b = Vec3A::new(x + 1.0, y, 0.0);
            let c = Vec3A::new(x + 1.0, y + 1.0, 0.0);
            let d = Vec3A::new(x, y + 1.0, 0.0);
            let p = RayPre::new(&r);
            assert!(zero_edge(&p, [a, b, c]) || zero_edge(&p, [a, c, d]));
            hits += tri1(r, [a, b, c]).is_some() as usize + tri1(r, [a, c, d]).is_some() as usize;
        }
    }
    assert!(hits >= 1);
    // T4 (closed mesh) and T13 (f32 vs f64 oracle) hold for the 4-lane kernel because it is
    // bit-identical to the scalar kernel (random test above), which the foundation tests check.
}

// ---------------------------------------------------------------------------------------------
// Wide packets (AVX2 / AVX-512 / 4-lane chunks)

use dynray::kernels::{intersect_tri_n_isa, slab_n_isa, Isa, RayN, RayPreN};

fn check_wide<const N: usize>(isa: Isa, seed: u64, packets: usize) -> (usize, usize) {
    let mut r = Rng::new(seed);
    let (mut bad, mut hits) = (0, 0);
    for _ in 0..packets {
        // Slab: adversarial rays.
        let rays: Vec<Ray> = (0..N).map(|_| adversarial_ray(&mut r)).collect();
        let b = random_box(&mut r);
        let rn = RayN::<N>::from_rays(&rays);
        let t_max: [f32; N] = std::array::from_fn(|i| {
            if r.below(3) == 0 {
                r.range(0.0, 5.0)
            } else {
                rays[i].t_max
            }
        });
        let s = slab_n_isa(isa, &rn, &b, &t_max);
        for i in 0..N {
            let want = if rays[i].is_valid() {
                b.intersect_ray(&rays[i].with_range(rays[i].t_min, t_max[i]))
            } else {
                None
            };
            let got = s.hit >> i & 1 != 0;
            bad += match want {
                Some((w0, w1)) => !(got && s.t_near[i] == w0 && s.t_far[i] == w1) as usize,
                None => got as usize,
            };
        }
        // Triangle: four 4-ray cases glued together (mixed and uniform axes).
        let mut tr = Vec::with_capacity(N);
        let mut tri = [Vec3A::ZERO; 3];
        let uniform = r.below(2) == 0;
        while tr.len() < N {
            let (rays4, v) = random_tri_case(&mut r);
            if tr.is_empty() {
                tri = v;
            }
            for ray in rays4 {
                if uniform {
                    // Force one dominant axis (+z) for the whole packet.
                    let mut ray = ray;
                    ray.dir.z = ray.dir.x.abs() + ray.dir.y.abs() + 0.5;
                    tr.push(ray);
                } else {
                    tr.push(ray);
                }
            }
        }
        tr.truncate(N);
        let rn = RayN::<N>::from_rays(&tr);
        let pre = RayPreN::new(&rn);
        if uniform {
            // The wide kernels (not the 4-lane fallback) run on these packets.
            let huge = tr.iter().any(|x| x.dir.abs().max_element() > 1e6);
            assert!(pre.is_uniform() || huge);
        }
        let tm: [f32; N] = std::array::from_fn(|i| tr[i].t_max);
        let h = intersect_tri_n_isa(isa, &pre, tri[0], tri[1], tri[2], &tm);
        for (i, ray) in tr.iter().enumerate() {
            let want = ray
                .is_valid()
                .then(|| intersect_f32(&RayPre::new(ray), tri[0], tri[1], tri[2]))
                .flatten();
            let got = h.hit >> i & 1 != 0;
            bad += match want {
                Some(w) => {
                    hits += 1;
                    !(got
                        && w.t.to_bits() == h.t[i].to_bits()
                        && w.u.to_bits() == h.u[i].to_bits()
                        && w.v.to_bits() == h.v[i].to_bits()) as usize
                }
                None => got as usize,
            };
        }
    }
    (bad, hits)
}

#[test]
fn wide_paths_match_scalar_on_every_available_isa() {
    let isas = Isa::available();
    println!("available: {:?}, detected {:?}", isas, Isa::detect());
    if cfg!(feature = "force-scalar") {
        assert_eq!(isas, vec![Isa::Lane4]);
    }
    for isa in isas {
        let (bad, hits): (usize, usize) = (0..32u64)
            .into_par_iter()
            .map(|c| {
                let a = check_wide::<16>(isa, 0x16_000 + c, N / 32 / 16 / 2);
                let b = check_wide::<8>(isa, 0x8_000 + c, N / 32 / 8 / 4);
                let d = check_wide::<4>(isa, 0x4_000 + c, N / 32 / 4 / 4);
                (a.0 + b.0 + d.0, a.1 + b.1 + d.1)
            })
            .reduce(|| (0, 0), |x, y| (x.0 + y.0, x.1 + y.1));
        println!("{}: {hits} triangle hits, {bad} mismatches", isa.name());
        assert!(hits > 10_000);
        assert_eq!(bad, 0, "{isa:?}");
    }
}
