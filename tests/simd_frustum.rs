//! Frustum classification: conservativeness against per-ray f64 tests over 10^7 random
//! (packet, box) and (packet, triangle) pairs, false-positive rates printed, and the corner-only
//! test's false negative on the notes' counterexample.

mod common;

use dynray::kernels::Frustum;
use dynray::kernels::{intersect_f32, intersect_f64, RayPre, RayPre64};
use dynray::procedural::Rng;
use dynray::{Aabb, Ray};
use glam::Vec3A;
use rayon::prelude::*;

/// f64 slab test of the half-line `o + t d`, `t >= 0` against the closed box.
fn hits_box_f64(o: Vec3A, d: Vec3A, b: &Aabb) -> bool {
    common::slab_f64(o, d, (0.0, f64::INFINITY), b)
}

/// A random packet: common origin, `n` directions sharing signs (some with zero components),
/// spread from very narrow to wide.
fn packet(r: &mut Rng, n: usize) -> (Vec3A, Vec<Vec3A>) {
    let o = Vec3A::new(r.range(-4.0, 4.0), r.range(-4.0, 4.0), r.range(-4.0, 4.0));
    let sign = Vec3A::new(
        if r.below(2) == 0 { 1.0 } else { -1.0 },
        if r.below(2) == 0 { 1.0 } else { -1.0 },
        if r.below(2) == 0 { 1.0 } else { -1.0 },
    );
    let base = r.unit_vec().abs();
    let spread = [1e-4, 1e-2, 0.1, 0.5][r.below(4) as usize];
    let zero_axis = if r.below(8) == 0 {
        Some(r.below(3) as usize)
    } else {
        None
    };
    let dirs = (0..n)
        .map(|_| {
            let mut d = (base + r.unit_vec() * spread).abs() + Vec3A::splat(1e-3);
            if let Some(a) = zero_axis {
                d[a] = 0.0;
            }
            d * sign
        })
        .collect();
    (o, dirs)
}

/// A box near the packet: around a point on a random ray (or near it), random size.
fn near_box(r: &mut Rng, o: Vec3A, dirs: &[Vec3A]) -> Aabb {
    let d = dirs[r.below(dirs.len() as u64) as usize];
    let t = r.range(-0.5, 6.0);
    let dist = (d * t).length().max(1e-3);
    let c = o + d * t + r.unit_vec() * dist * [0.0, 0.01, 0.1, 0.5][r.below(4) as usize];
    let h =
        Vec3A::new(r.f32(), r.f32(), r.f32()) * dist * [0.001, 0.01, 0.1, 1.0][r.below(4) as usize];
    let mut b = Aabb::new(c - h, c + h);
    if r.below(8) == 0 {
        let a = r.below(3) as usize;
        b.max[a] = b.min[a]; // flat box
    }
    b
}

#[derive(Default, Debug, Clone, Copy)]
struct Tally {
    pairs: u64,
    touched: u64,
    untouched: u64,
    false_neg: u64,
    culled_untouched: u64,
}

impl Tally {
    fn add(self, o: Tally) -> Tally {
        Tally {
            pairs: self.pairs + o.pairs,
            touched: self.touched + o.touched,
            untouched: self.untouched + o.untouched,
            false_neg: self.false_neg + o.false_neg,
            culled_untouched: self.culled_untouched + o.culled_untouched,
        }
    }
    fn record(&mut self, touched: bool, culled: bool) {
        self.pairs += 1;
        if touched {
            self.touched += 1;
            self.false_neg += culled as u64;
        } else {
            self.untouched += 1;
            self.culled_untouched += culled as u64;
        }
    }
    /// Share of untouched cells that the test failed to cull.
    fn fp_rate(&self) -> f64 {
        1.0 - self.culled_untouched as f64 / self.untouched.max(1) as f64
    }
}

const PAIRS: u64 = 10_000_000;
const RAYS: usize = 8;
const PER_PACKET: u64 = 32;

#[test]
fn box_culling_is_conservative() {
    let chunks = 64u64;
    let (plane, proj, corner) = (0..chunks)
        .into_par_iter()
        .map(|c| {
            let mut r = Rng::new(0xf00 + c);
            let (mut plane, mut proj, mut corner) =
                (Tally::default(), Tally::default(), Tally::default());
            for _ in 0..PAIRS.div_ceil(chunks * PER_PACKET) {
                let (o, dirs) = packet(&mut r, RAYS);
                let Some(f) = Frustum::from_rays(o, &dirs) else {
                    panic!("equal-sign packet rejected");
                };
                for _ in 0..PER_PACKET {
                    let b = near_box(&mut r, o, &dirs);
                    let touched = dirs.iter().any(|&d| hits_box_f64(o, d, &b));
                    plane.record(touched, f.cull_box(&b));
                    proj.record(touched, f.cull_box_projected(&b));
                    corner.record(touched, f.corner_only(&b));
                }
            }
            (plane, proj, corner)
        })
        .reduce(Default::default, |a, b| {
            (a.0.add(b.0), a.1.add(b.1), a.2.add(b.2))
        });
    for (name, t) in [
        ("plane/p-vertex", plane),
        ("projected", proj),
        ("corner-only", corner),
    ] {
        println!(
            "{name}: {} pairs, {} touched, false negatives {}, false-positive rate {:.4}",
            t.pairs,
            t.touched,
            t.false_neg,
            t.fp_rate()
        );
    }
    assert!(plane.pairs >= PAIRS && plane.touched > plane.pairs / 10);
    assert_eq!(plane.false_neg, 0);
    assert_eq!(proj.false_neg, 0);
    // Both exact tests cull most boxes that no ray touches.
    assert!(plane.fp_rate() < 0.9 && proj.fp_rate() < 0.9);
}

#[test]
fn triangle_culling_is_conservative() {
    let chunks = 64u64;
    let t = (0..chunks)
        .into_par_iter()
        .map(|c| {
            let mut r = Rng::new(0x7a1 + c);
            let (mut t, mut f32_fn) = (Tally::default(), 0u64);
            for _ in 0..PAIRS.div_ceil(chunks * PER_PACKET) {
                let (o, dirs) = packet(&mut r, RAYS);
                let f = Frustum::from_rays(o, &dirs).expect("equal-sign packet");
                let pre: Vec<(RayPre64, RayPre)> = dirs
                    .iter()
                    .map(|&d| (RayPre64::new(&Ray::new(o, d)), RayPre::new(&Ray::new(o, d))))
                    .collect();
                for _ in 0..PER_PACKET {
                    let b = near_box(&mut r, o, &dirs);
                    let v = [0, 1, 2]
                        .map(|_| b.min + (b.max - b.min) * Vec3A::new(r.f32(), r.f32(), r.f32()));
                    let touched = pre
                        .iter()
                        .any(|(p, _)| intersect_f64(p, v[0], v[1], v[2]).is_some());
                    let touched32 = pre
                        .iter()
                        .any(|(_, p)| intersect_f32(p, v[0], v[1], v[2]).is_some());
                    let culled = f.cull_triangle(v[0], v[1], v[2]);
                    t.record(touched, culled);
                    f32_fn += (touched32 && culled) as u64;
                }
            }
            (t, f32_fn)
        })
        .reduce(|| (Tally::default(), 0), |a, b| (a.0.add(b.0), a.1 + b.1));
    let (t, f32_fn) = t;
    println!(
        "cull_triangle: {} pairs, {} hit, false negatives {} (f64 oracle) / {} (f32 kernel), false-positive rate {:.4}",
        t.pairs, t.touched, t.false_neg, f32_fn, t.fp_rate()
    );
    assert!(t.pairs >= PAIRS && t.touched > t.pairs / 20);
    assert_eq!(t.false_neg, 0);
    assert_eq!(f32_fn, 0);
}

#[test]
fn split_sides_is_conservative() {
    let chunks = 32u64;
    let (bad, total, both) = (0..chunks)
        .into_par_iter()
        .map(|c| {
            let mut r = Rng::new(0x5b1 + c);
            let (mut bad, mut total, mut both) = (0u64, 0u64, 0u64);
            for _ in 0..20_000 {
                let (o, dirs) = packet(&mut r, RAYS);
                let f = Frustum::from_rays(o, &dirs).expect("equal-sign packet");
                let ranges: Vec<(f32, f32)> = dirs
                    .iter()
                    .map(|_| {
                        let a = r.range(0.0, 4.0);
                        (a, a + r.range(0.0, 4.0))
                    })
                    .collect();
                let lo = ranges.iter().map(|x| x.0).fold(f32::INFINITY, f32::min);
                let hi = ranges.iter().map(|x| x.1).fold(0.0, f32::max);
                for _ in 0..8 {
                    let axis = r.below(3) as usize;
                    let d = dirs[r.below(RAYS as u64) as usize];
                    let pos = o[axis] + d[axis] * r.range(-1.0, 9.0);
                    let (below, above) = f.split_sides(axis, pos, (lo, hi));
                    let (mut tb, mut ta) = (false, false);
                    for (dir, &(t0, t1)) in dirs.iter().zip(&ranges) {
                        let x0 = o[axis] as f64 + t0 as f64 * dir[axis] as f64;
                        let x1 = o[axis] as f64 + t1 as f64 * dir[axis] as f64;
                        let p = pos as f64;
                        tb |= x0.min(x1) <= p;
                        ta |= x0.max(x1) >= p;
                    }
                    total += 1;
                    bad += ((tb && !below) || (ta && !above)) as u64;
                    both += (below && above) as u64;
                }
            }
            (bad, total, both)
        })
        .reduce(|| (0, 0, 0), |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2));
    println!("split_sides: {total} planes, {bad} false negatives, {both} both sides");
    assert_eq!(bad, 0);
    assert!(both < total);
}

#[test]
fn mixed_signs_and_invalid_rays_give_no_frustum() {
    let o = Vec3A::ZERO;
    assert!(Frustum::from_rays(o, &[]).is_none());
    assert!(
        Frustum::from_rays(o, &[Vec3A::new(1.0, 1.0, 1.0), Vec3A::new(-1.0, 1.0, 1.0)]).is_none()
    );
    // +0 and -0 differ in sign (classified by 1/d).
    assert!(
        Frustum::from_rays(o, &[Vec3A::new(0.0, 1.0, 1.0), Vec3A::new(-0.0, 1.0, 1.0)]).is_none()
    );
    assert!(Frustum::from_rays(o, &[Vec3A::ZERO]).is_none());
    assert!(Frustum::from_rays(o, &[Vec3A::new(f32::NAN, 1.0, 1.0)]).is_none());
    assert!(Frustum::from_rays(Vec3A::splat(f32::INFINITY), &[Vec3A::ONE]).is_none());
    let f = Frustum::from_rays(o, &[Vec3A::new(0.0, 1.0, 2.0), Vec3A::new(0.0, 2.0, 1.0)]).unwrap();
    assert_eq!(f.neg(), [false; 3]);
    assert_eq!(f.inv_min()[0], f32::INFINITY);
}

#[test]
fn corner_only_misses_interior_box_of_notes_counterexample() {
    // Ray A lies in the plane of corner rays B and C (halfway between them); a small box on A
    // is hit by A but by none of the four corner rays.
    let o = Vec3A::ZERO;
    let corners = [
        Vec3A::new(-1.0, -1.0, 4.0),
        Vec3A::new(1.0, -1.0, 4.0),
        Vec3A::new(1.0, 1.0, 4.0),
        Vec3A::new(-1.0, 1.0, 4.0),
    ];
    let (b, c) = (corners[1], corners[2]);
    let a = (b + c) * 0.5;
    let p = a * 2.0;
    let bx = Aabb::new(p - Vec3A::splat(0.05), p + Vec3A::splat(0.05));
    assert!(hits_box_f64(o, a, &bx));
    assert!(corners.iter().all(|&d| !hits_box_f64(o, d, &bx)));
    // The same holds with corner rays of mixed sign on x/y, so build the frustum on a quadrant.
    let q = [
        Vec3A::new(0.1, 0.1, 4.0),
        Vec3A::new(1.0, 0.1, 4.0),
        Vec3A::new(1.0, 1.0, 4.0),
        Vec3A::new(0.1, 1.0, 4.0),
    ];
    let f = Frustum::from_corners(o, &q).unwrap();
    let a = (q[1] + q[2]) * 0.5;
    let p = a * 2.0;
    let bx = Aabb::new(p - Vec3A::splat(0.05), p + Vec3A::splat(0.05));
    assert!(hits_box_f64(o, a, &bx));
    assert!(
        f.corner_only(&bx),
        "corner-only test culls a box that ray A hits"
    );
    assert!(!f.cull_box(&bx));
    assert!(!f.cull_box_projected(&bx));
}
