//! Interval-arithmetic culling of a node's four children for a whole packet of rays with a
//! common origin (Wald, Boulos, Shirley 2007, §3.2, "interval arithmetic" frustum test; the
//! same bound as the kd-tree's [`Beam`](crate::accel::kdtree::Beam), algorithms.md §3.3).
//!
//! Over rays `o + t·d_r` whose `1/d_r,k` lie in `[imin_k, imax_k]` (one sign per axis), the
//! slab distances to a box are bounded by products of the coordinate differences with the ends
//! of the interval, so a box is missed by every ray when
//!
//! `max_k min_r (near_k − o_k)/d_r,k  >  min(t_max, min_k max_r (far_k − o_k)/d_r,k)`
//!
//! compared with a relative margin `CULL_PAD` that covers the rays' own slab rounding (exit
//! scale `1 + 2γ(3)`). An axis on which the rays' signs differ gives no bound (the test only
//! loosens); NaN from `0·inf` is swallowed by the running interval. The four children are
//! tested at once, one per lane ([`PacketFrustum::cull4`]); `PacketFrustum::cull_scalar` is
//! the scalar twin.

use super::node::{Node4, RelBoxes};
use crate::accel::TileRays;
#[cfg(test)]
use crate::math::Aabb;
use crate::math::ENTRY_PAD;
use crate::simd::F32x4;
use glam::Vec3A;

/// Relative margin of the cull comparison.
const CULL_PAD: f32 = 1e-6;

/// The interval bounds of a packet's directions (common origin).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct PacketFrustum {
    origin: Vec3A,
    inv_min: [f32; 3],
    inv_max: [f32; 3],
    /// Sign bit of every ray's `1/d` on the axis.
    neg: [bool; 3],
    /// The rays' signs differ on the axis: it gives no bound.
    mixed: [bool; 3],
}

impl PacketFrustum {
    /// The bounds of the rays of `rect` `(x, y, w, h)` of `tile` (row-major): [`PacketFrustum::new`]
    /// over their directions, the bounds `from_chunks` gives over the chunks filled from
    /// them, without filling any.
    ///
    /// One pass of vector min, max and sign masks per ray, with no per-ray validity test: the
    /// pass also sums `d · 0` (NaN when some direction is not finite), and only a packet with a
    /// non-finite direction, or whose bounds contain `0` on every axis (a zero direction may be
    /// among them), is redone by [`PacketFrustum::new`]. Otherwise every direction is valid and
    /// the bounds and signs are `new`'s.
    #[inline]
    pub(crate) fn of_rect(tile: &TileRays, (x0, y0, w, h): (u32, u32, u32, u32)) -> Option<Self> {
        let rows = (y0..y0 + h).map(|y| {
            let row = (y * tile.width + x0) as usize;
            &tile.dirs[row..row + w as usize]
        });
        if !tile.origin.is_finite() {
            return None;
        }
        let (mut lo, mut hi) = (Vec3A::INFINITY, Vec3A::NEG_INFINITY);
        let (mut all_neg, mut any_neg) = (7u32, 0u32);
        let mut poison = Vec3A::ZERO;
        for row in rows.clone() {
            for &d in row {
                lo = lo.min(d);
                hi = hi.max(d);
                let m = d.is_negative_bitmask();
                all_neg &= m;
                any_neg |= m;
                poison += d * 0.0;
            }
        }
        let zero_inside = (lo.cmple(Vec3A::ZERO) & hi.cmpge(Vec3A::ZERO)).all();
        if !poison.is_finite() || zero_inside || w == 0 || h == 0 {
            return Self::new(tile.origin, rows.flatten().copied());
        }
        let (imin, imax) = (Vec3A::ONE / hi, Vec3A::ONE / lo);
        Some(PacketFrustum {
            origin: tile.origin,
            inv_min: imin.to_array(),
            inv_max: imax.to_array(),
            neg: [0, 1, 2].map(|k| all_neg >> k & 1 != 0),
            mixed: [0, 1, 2].map(|k| (any_neg ^ all_neg) >> k & 1 != 0),
        })
    }

    /// The bounds of the valid directions among `dirs` (finite, non-zero) from `origin`; `None`
    /// when the origin is not finite or no direction is valid.
    #[inline]
    pub(crate) fn new(origin: Vec3A, dirs: impl IntoIterator<Item = Vec3A>) -> Option<Self> {
        if !origin.is_finite() {
            return None;
        }
        // No division per ray: `1/d` is decreasing on each sign's half-line and rounding is
        // monotonic, so over rays of one sign `min fl(1/d) = fl(1/max d)` and
        // `max fl(1/d) = fl(1/min d)` (as the kd-tree's `Beam::of_block`).
        let mut lo = Vec3A::INFINITY;
        let mut hi = Vec3A::NEG_INFINITY;
        let (mut all_neg, mut any_neg) = (7u32, 0u32);
        let mut any = false;
        for d in dirs {
            if !d.is_finite() || d == Vec3A::ZERO {
                continue;
            }
            any = true;
            lo = lo.min(d);
            hi = hi.max(d);
            // Sign of `1/d`: the sign bit of `d` (±0 gives ±inf).
            let m = d.is_negative_bitmask();
            all_neg &= m;
            any_neg |= m;
        }
        let (imin, imax) = (Vec3A::ONE / hi, Vec3A::ONE / lo);
        any.then(|| PacketFrustum {
            origin,
            inv_min: imin.to_array(),
            inv_max: imax.to_array(),
            neg: [0, 1, 2].map(|k| all_neg >> k & 1 != 0),
            mixed: [0, 1, 2].map(|k| (any_neg ^ all_neg) >> k & 1 != 0),
        })
    }

    /// `PacketFrustum::new` (the scalar twin) over the active lanes of chunks of 16 rays (`(d[axis][lane],
    /// active bits)`; an active lane's direction must be finite and non-zero), four lanes at a
    /// time: the same bounds and signs.
    pub(crate) fn from_chunks<'a>(
        origin: Vec3A,
        chunks: impl IntoIterator<Item = (&'a [[f32; 16]; 3], u32)>,
    ) -> Option<Self> {
        if !origin.is_finite() {
            return None;
        }
        let mut lo = [F32x4::splat(f32::INFINITY); 3];
        let mut hi = [F32x4::splat(f32::NEG_INFINITY); 3];
        let (mut all_neg, mut any_neg) = ([true; 3], [false; 3]);
        let mut any = false;
        for (d, active) in chunks {
            for c in (0..4).filter(|&c| active >> (4 * c) & 0xf != 0) {
                any = true;
                let act = active >> (4 * c) & 0xf;
                let m = crate::simd::M32x4::from_bits(act);
                for a in 0..3 {
                    let r = &d[a][4 * c..4 * c + 4];
                    let x = F32x4::new(r[0], r[1], r[2], r[3]);
                    lo[a] = F32x4::select(m, x, lo[a]).min(lo[a]);
                    hi[a] = F32x4::select(m, x, hi[a]).max(hi[a]);
                    let neg = x.sign_mask().bitmask() & act;
                    all_neg[a] &= neg == act;
                    any_neg[a] |= neg != 0;
                }
            }
        }
        let lo = Vec3A::new(lo[0].hmin(), lo[1].hmin(), lo[2].hmin());
        let hi = Vec3A::new(hi[0].hmax(), hi[1].hmax(), hi[2].hmax());
        let (imin, imax) = (Vec3A::ONE / hi, Vec3A::ONE / lo);
        any.then(|| PacketFrustum {
            origin,
            inv_min: imin.to_array(),
            inv_max: imax.to_array(),
            neg: all_neg,
            mixed: [0, 1, 2].map(|k| any_neg[k] != all_neg[k]),
        })
    }

    /// The four children of `n` against the packet within `[0, t_max · ENTRY_PAD]` (`t_max`: the
    /// packet's farthest closest hit so far, padded as every slab test of the tree is,
    /// `docs/bvh.md`): bit `j` set when some
    /// ray may meet child `j`'s box, and a lower bound of the rays' entry distances per child.
    /// Empty slots are not masked here (callers AND with [`Node4::occupied`]).
    #[inline(always)]
    pub(crate) fn cull4(&self, n: &Node4, t_max: f32) -> (u32, F32x4) {
        self.cull4_rel(&n.relative(self.origin), t_max)
    }

    /// [`PacketFrustum::cull4`] of a node's boxes already taken relative to the packet's
    /// origin ([`Node4::relative`]).
    #[inline(always)]
    pub(crate) fn cull4_rel(&self, r: &RelBoxes, t_max: f32) -> (u32, F32x4) {
        let zero = F32x4::splat(0.0);
        let mut enter = zero;
        let mut exit = F32x4::splat(t_max * ENTRY_PAD);
        for k in 0..3 {
            if self.mixed[k] {
                continue;
            }
            let lo = F32x4::from_array(r.lo[k]);
            let hi = F32x4::from_array(r.hi[k]);
            let (xn, xf) = if self.neg[k] { (hi, lo) } else { (lo, hi) };
            let imin = F32x4::splat(self.inv_min[k]);
            let imax = F32x4::splat(self.inv_max[k]);
            let tn = F32x4::select(xn.cmpge(zero), xn * imin, xn * imax);
            let tf = F32x4::select(xf.cmpge(zero), xf * imax, xf * imin);
            enter = tn.max(enter);
            exit = tf.min(exit);
        }
        let pad = (enter.abs() + exit.abs()) * F32x4::splat(CULL_PAD);
        (enter.cmple(exit + pad).bitmask(), enter)
    }

    /// Scalar twin of `PacketFrustum::cull4` for one box: `Some(entry bound)` when some ray
    /// may meet `b` within `[0, t_max · ENTRY_PAD]`.
    #[cfg(test)]
    pub(crate) fn cull_scalar(&self, b: &Aabb, t_max: f32) -> Option<f32> {
        let mut enter = 0.0f32;
        let mut exit = t_max * ENTRY_PAD;
        for k in 0..3 {
            if self.mixed[k] {
                continue;
            }
            let lo = b.min[k] - self.origin[k];
            let hi = b.max[k] - self.origin[k];
            let (xn, xf) = if self.neg[k] { (hi, lo) } else { (lo, hi) };
            let tn = if xn >= 0.0 {
                xn * self.inv_min[k]
            } else {
                xn * self.inv_max[k]
            };
            let tf = if xf >= 0.0 {
                xf * self.inv_max[k]
            } else {
                xf * self.inv_min[k]
            };
            // `if a > b { a } else { b }`: NaN keeps the running value, as in the lanes.
            enter = if tn > enter { tn } else { enter };
            exit = if tf < exit { tf } else { exit };
        }
        let pad = (enter.abs() + exit.abs()) * CULL_PAD;
        (enter <= exit + pad).then_some(enter)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Ray;
    use crate::scene::procedural::Rng;

    fn random_node(rng: &mut Rng) -> Node4 {
        let mut n = Node4::default();
        for j in 0..4 {
            let c = Vec3A::new(
                rng.range(-4.0, 4.0),
                rng.range(-4.0, 4.0),
                rng.range(-4.0, 4.0),
            );
            let e = Vec3A::new(
                rng.range(0.0, 1.0),
                rng.range(0.0, 1.0),
                rng.range(0.0, 1.0),
            );
            // Some flat boxes, and boxes through the origin's planes.
            let e = if rng.f32() < 0.2 {
                e * Vec3A::new(1.0, 0.0, 1.0)
            } else {
                e
            };
            let c = if rng.f32() < 0.1 {
                c * Vec3A::new(0.0, 1.0, 1.0)
            } else {
                c
            };
            n.set_box(j, &Aabb::new(c - e, c + e));
            n.link[j] = j as u32;
        }
        n
    }

    /// `cull4` equals its scalar twin lane by lane, and is conservative: a child culled for the
    /// packet is missed by every ray of the packet (robust scalar slab test), including
    /// packets with zero direction components and mixed signs.
    #[test]
    fn cull4_matches_twin_and_never_culls_a_hit() {
        let mut rng = Rng::new(23);
        for it in 0..4000 {
            let origin = if it % 7 == 0 {
                Vec3A::ZERO
            } else {
                Vec3A::new(
                    rng.range(-3.0, 3.0),
                    rng.range(-3.0, 3.0),
                    rng.range(-3.0, 3.0),
                )
            };
            let base = rng.unit_vec();
            let spread = if it % 3 == 0 { 1.0 } else { 0.05 };
            let dirs: Vec<Vec3A> = (0..16)
                .map(|i| {
                    let mut d = base + rng.unit_vec() * spread;
                    if it % 5 == 0 {
                        d[i % 3] = if i % 2 == 0 { 0.0 } else { -0.0 };
                    }
                    d
                })
                .collect();
            let Some(f) = PacketFrustum::new(origin, dirs.iter().copied()) else {
                continue;
            };
            let n = random_node(&mut rng);
            let t_max = if it % 2 == 0 {
                f32::INFINITY
            } else {
                rng.range(0.0, 6.0)
            };
            let (mask, enter) = f.cull4(&n, t_max);
            for j in 0..4 {
                let b = n.child_box(j);
                let want = f.cull_scalar(&b, t_max);
                assert_eq!(mask >> j & 1 != 0, want.is_some(), "child {j} {f:?}");
                if let Some(w) = want {
                    assert_eq!(enter.lane(j).to_bits(), w.to_bits(), "child {j}");
                }
                for d in &dirs {
                    let ray = Ray::new(origin, *d).with_range(0.0, t_max * ENTRY_PAD);
                    if let Some((t0, _)) = b.intersect_ray(&ray) {
                        let e = want.unwrap_or_else(|| panic!("culled a hit: {ray:?} {b:?}"));
                        assert!(e <= t0 * (1.0 + 1e-5) + 1e-30, "entry bound {e} > {t0}");
                    }
                }
            }
        }
    }

    /// `from_chunks` over the active lanes gives `new`'s signs, and its bounds on every axis
    /// with one sign (where `new`'s own running minimum cannot depend on the order of `±0`).
    #[test]
    #[allow(clippy::needless_range_loop)] // lanes index several SoA arrays
    fn from_chunks_equals_new() {
        let mut rng = Rng::new(5);
        for it in 0..3000 {
            let base = rng.unit_vec();
            let nc = 1 + rng.below(4) as usize;
            let mut chunks = vec![([[0.0f32; 16]; 3], 0u32); nc];
            let mut dirs = Vec::new();
            for (d, act) in chunks.iter_mut() {
                for i in 0..16 {
                    let mut v = base + rng.unit_vec() * if it % 2 == 0 { 0.05 } else { 1.0 };
                    if rng.below(6) == 0 {
                        v[rng.below(3) as usize] = if rng.below(2) == 0 { 0.0 } else { -0.0 };
                    }
                    for a in 0..3 {
                        d[a][i] = v[a];
                    }
                    if rng.below(5) != 0 {
                        *act |= 1 << i;
                        dirs.push(v);
                    }
                }
            }
            let origin = Vec3A::new(rng.range(-3.0, 3.0), 1.0, 2.0);
            let want = PacketFrustum::new(origin, dirs.iter().copied());
            let got = PacketFrustum::from_chunks(origin, chunks.iter().map(|(d, a)| (d, *a)));
            let (Some(w), Some(g)) = (want, got) else {
                assert_eq!(want.is_none(), got.is_none());
                continue;
            };
            assert_eq!((w.neg, w.mixed), (g.neg, g.mixed));
            for k in (0..3).filter(|&k| !w.mixed[k]) {
                assert_eq!(w.inv_min[k].to_bits(), g.inv_min[k].to_bits());
                assert_eq!(w.inv_max[k].to_bits(), g.inv_max[k].to_bits());
            }
        }
    }

    /// `of_rect` (one pass, the validity test only on suspect packets) gives `new`'s bounds and
    /// signs over the rectangle's directions, with zero, signed-zero, infinite and NaN
    /// components among them, and `None` for a non-finite origin.
    #[test]
    fn of_rect_equals_new() {
        let mut rng = Rng::new(11);
        for it in 0..3000 {
            let below = |rng: &mut Rng, n: u32| rng.below(n as u64) as u32;
            let (tw, th) = (1 + below(&mut rng, 12), 1 + below(&mut rng, 12));
            let base = rng.unit_vec();
            let spread = if it % 2 == 0 { 0.05 } else { 1.0 };
            let dirs: Vec<Vec3A> = (0..tw * th)
                .map(|_| {
                    let mut v = base + rng.unit_vec() * spread;
                    match rng.below(40) {
                        0 => v = Vec3A::ZERO,
                        1 => v[rng.below(3) as usize] = -0.0,
                        2 => v[rng.below(3) as usize] = 0.0,
                        3 => v[rng.below(3) as usize] = f32::INFINITY,
                        4 => v[rng.below(3) as usize] = f32::NAN,
                        _ => {}
                    }
                    v
                })
                .collect();
            let (x0, y0) = (below(&mut rng, tw), below(&mut rng, th));
            let (w, h) = (1 + below(&mut rng, tw - x0), 1 + below(&mut rng, th - y0));
            let origin = match it % 50 {
                0 => Vec3A::new(f32::NAN, 0.0, 0.0),
                _ => Vec3A::new(rng.range(-3.0, 3.0), 1.0, 2.0),
            };
            let tile = TileRays {
                origin,
                dirs: &dirs,
                width: tw,
                t_max: f32::INFINITY,
            };
            let rect: Vec<Vec3A> = (y0..y0 + h)
                .flat_map(|y| (x0..x0 + w).map(move |x| (x, y)))
                .map(|(x, y)| dirs[(y * tw + x) as usize])
                .collect();
            let want = PacketFrustum::new(origin, rect);
            let got = PacketFrustum::of_rect(&tile, (x0, y0, w, h));
            let (Some(wf), Some(g)) = (want, got) else {
                assert_eq!(want.is_none(), got.is_none(), "it {it}");
                continue;
            };
            assert_eq!((wf.neg, wf.mixed), (g.neg, g.mixed), "it {it}");
            for k in (0..3).filter(|&k| !wf.mixed[k]) {
                assert_eq!(wf.inv_min[k].to_bits(), g.inv_min[k].to_bits(), "it {it}");
                assert_eq!(wf.inv_max[k].to_bits(), g.inv_max[k].to_bits(), "it {it}");
            }
        }
    }

    #[test]
    fn no_valid_direction_gives_none() {
        assert!(PacketFrustum::new(Vec3A::ZERO, [Vec3A::ZERO, Vec3A::NAN]).is_none());
        assert!(PacketFrustum::new(Vec3A::INFINITY, [Vec3A::X]).is_none());
    }
}
