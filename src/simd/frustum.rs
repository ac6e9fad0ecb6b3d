//! Frustum of a common-origin ray packet and the frustum–cell classification used by packet
//! traversals.
//!
//! * Construction (docs/algorithms.md §3.3, §4.4): all rays share the origin `o` and the signs of
//!   their direction components (classified by `1/d`, so `-0` is negative; Williams et al.
//!   2005). Along the dominant axis `K` every ray has slopes `σ_a = d_a / |d_K|`; the frustum is
//!   the *slope box* `σ_a ∈ [σmin_a, σmax_a]` (rounded outward by one ulp, so every ray of the
//!   set lies inside in exact arithmetic). Its four side planes through `o` are
//!   `q_U − σmin_U·δ ≥ 0`, `σmax_U·δ − q_U ≥ 0` (same for V) with `q = p − o`,
//!   `δ = s_K·q_K`, i.e. inward normals `e_U − σmin_U·s_K·e_K` and `−e_U + σmax_U·s_K·e_K`
//!   (§4.6). Its four corner rays `s_K·e_K + σ_U·e_U + σ_V·e_V` span a cone containing every
//!   ray of the set (a ray's direction is a non-negative combination of them).
//! * [`Frustum::cull_box`]: plane / p-vertex test (Assarsson & Möller 2000; "inverse frustum
//!   culling", Reshetov et al. 2005, §3.4): four planes in one register; a box is culled when
//!   its p-vertex lies outside one plane, or it lies behind the origin on some axis.
//! * [`Frustum::cull_box_projected`]: the 2D projected corner-ray test (§3.5): cull when, for a
//!   pair of axes (p, q), every corner ray enters slab p after it leaves slab q, evaluated in
//!   the division-free form `(p_near − o_p)·s_p·|d_q| > (q_far − o_q)·s_q·|d_p|`, which is linear
//!   in `|d|`, so it holds for every ray in the corner rays' cone (no false negatives for
//!   common-origin equal-sign packets).
//! * [`Frustum::split_sides`]: which sides of a split plane the packet can touch, from the
//!   min/max reciprocal directions.
//! * [`Frustum::cull_triangle`]: all three vertices outside one side plane (§4.6).
//! * [`Frustum::corner_only`]: **inexact on purpose**: culls a box that none of the four corner
//!   rays hits, which misses boxes that only interior rays reach (the notes' warning).
//!
//! Rounding: every culling decision requires its f32 quantity to clear a margin of
//! `4·f32::EPSILON` times the magnitude of the terms (at least twice the rounding error bound)
//! plus `1e-37` absolute, so f32 rounding can only produce a false positive (no cull), never a
//! false negative.

use super::{slab4, F32x4, M32x4, Ray4};
use crate::math::{Aabb, Ray};
use glam::Vec3A;

/// Relative margin of the culling decisions (see the module docs).
pub(crate) const FRUSTUM_EPS: f32 = 4.0 * f32::EPSILON;
/// Absolute margin (covers denormal products).
const TINY: f32 = 1e-37;

/// The frustum of a common-origin packet whose directions share signs.
#[derive(Clone, Copy, Debug)]
pub struct Frustum {
    origin: Vec3A,
    neg: [bool; 3],
    k: usize,
    slope_min: [f32; 3],
    slope_max: [f32; 3],
    inv_min: [f32; 3],
    inv_max: [f32; 3],
    /// Inward normals of the four side planes (lanes: U lower, U upper, V lower, V upper),
    /// through the origin.
    n: [F32x4; 3],
    /// `n[a] >= 0` per plane: the p-vertex takes `max[a]`, else `min[a]`.
    pmax: [M32x4; 3],
    /// Corner ray directions, SoA.
    corner: [F32x4; 3],
}

fn next_up(x: f32) -> f32 {
    if x.is_nan() || x == f32::INFINITY {
        return x;
    }
    if x == 0.0 {
        return f32::from_bits(1);
    }
    let b = x.to_bits();
    f32::from_bits(if x > 0.0 { b + 1 } else { b - 1 })
}

fn next_down(x: f32) -> f32 {
    -next_up(-x)
}

impl Frustum {
    /// The frustum of rays `origin + t·dirs[i]`, `t >= 0`. `None` when `dirs` is empty, the
    /// origin or a direction is not finite, a direction is zero, or the directions do not all
    /// share signs (then the caller splits the packet or traces it per ray).
    pub fn from_rays(origin: Vec3A, dirs: &[Vec3A]) -> Option<Frustum> {
        let first = *dirs.first()?;
        if !origin.is_finite() {
            return None;
        }
        let sign = |d: Vec3A| [0, 1, 2].map(|a| (1.0 / d[a]).is_sign_negative());
        let neg = sign(first);
        let mut min_abs = [f32::INFINITY; 3];
        let mut inv_min = [f32::INFINITY; 3];
        let mut inv_max = [f32::NEG_INFINITY; 3];
        for &d in dirs {
            if !d.is_finite() || d == Vec3A::ZERO || sign(d) != neg {
                return None;
            }
            for a in 0..3 {
                min_abs[a] = min_abs[a].min(d[a].abs());
                let inv = 1.0 / d[a];
                inv_min[a] = inv_min[a].min(inv);
                inv_max[a] = inv_max[a].max(inv);
            }
        }
        // Dominant axis: the first ray's largest component, unless some ray is zero there.
        let a0 = first.abs();
        let mut order = [0usize, 1, 2];
        order.sort_by(|&i, &j| a0[j].total_cmp(&a0[i]));
        let k = order.into_iter().find(|&a| min_abs[a] > 0.0)?;
        let mut slope_min = [0.0f32; 3];
        let mut slope_max = [0.0f32; 3];
        for a in 0..3 {
            if a == k {
                let s = if neg[k] { -1.0 } else { 1.0 };
                slope_min[a] = s;
                slope_max[a] = s;
                continue;
            }
            let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
            for &d in dirs {
                let s = d[a] / d[k].abs();
                lo = lo.min(next_down(s));
                hi = hi.max(next_up(s));
            }
            // The true slopes keep the axis sign; clamp the outward rounding at zero.
            if neg[a] {
                hi = hi.min(0.0);
            } else {
                lo = lo.max(0.0);
            }
            slope_min[a] = lo;
            slope_max[a] = hi;
        }
        let (u, v) = ((k + 1) % 3, (k + 2) % 3);
        let sk = if neg[k] { -1.0 } else { 1.0 };
        let mut n = [[0.0f32; 4]; 3];
        n[u][0] = 1.0;
        n[k][0] = -slope_min[u] * sk;
        n[u][1] = -1.0;
        n[k][1] = slope_max[u] * sk;
        n[v][2] = 1.0;
        n[k][2] = -slope_min[v] * sk;
        n[v][3] = -1.0;
        n[k][3] = slope_max[v] * sk;
        let n = n.map(F32x4::from_array);
        let zero = F32x4::splat(0.0);
        let pmax = n.map(|c| c.cmpge(zero));
        let mut corner = [[0.0f32; 4]; 3];
        corner[k] = [sk; 4];
        corner[u] = [slope_min[u], slope_max[u], slope_max[u], slope_min[u]];
        corner[v] = [slope_min[v], slope_min[v], slope_max[v], slope_max[v]];
        Some(Frustum {
            origin,
            neg,
            k,
            slope_min,
            slope_max,
            inv_min,
            inv_max,
            n,
            pmax,
            corner: corner.map(F32x4::from_array),
        })
    }

    /// The frustum of the four corner rays of a tile (e.g. a pinhole camera's tile corners):
    /// it contains every ray whose direction is a non-negative combination of the corners.
    pub fn from_corners(origin: Vec3A, corners: &[Vec3A; 4]) -> Option<Frustum> {
        Self::from_rays(origin, corners)
    }

    /// The common origin.
    pub fn origin(&self) -> Vec3A {
        self.origin
    }
    /// `neg[a]`: the rays' direction component `a` is negative (or `-0`).
    pub fn neg(&self) -> [bool; 3] {
        self.neg
    }
    /// The dominant axis `K` (every ray has `d_K != 0`).
    pub fn dominant_axis(&self) -> usize {
        self.k
    }
    /// Lower bounds of the slopes `d_a / |d_K|` (exactly `±1` on `K`).
    pub fn slope_min(&self) -> [f32; 3] {
        self.slope_min
    }
    /// Upper bounds of the slopes `d_a / |d_K|`.
    pub fn slope_max(&self) -> [f32; 3] {
        self.slope_max
    }
    /// Smallest `1/d_a` over the rays (as each ray computes it; `±inf` for zero components).
    pub fn inv_min(&self) -> [f32; 3] {
        self.inv_min
    }
    /// Largest `1/d_a` over the rays.
    pub fn inv_max(&self) -> [f32; 3] {
        self.inv_max
    }
    /// The four corner ray directions (`|d_K| = 1`).
    pub fn corners(&self) -> [Vec3A; 4] {
        let c = self.corner.map(F32x4::to_array);
        [0, 1, 2, 3].map(|i| Vec3A::new(c[0][i], c[1][i], c[2][i]))
    }
    /// Inward normals of the four side planes through the origin.
    pub fn planes(&self) -> [Vec3A; 4] {
        let c = self.n.map(F32x4::to_array);
        [0, 1, 2, 3].map(|i| Vec3A::new(c[0][i], c[1][i], c[2][i]))
    }

    /// True when the box lies behind the origin on some axis: every ray moves away from it.
    /// Exact (`<` on f32 coordinates).
    #[inline]
    pub fn behind(&self, b: &Aabb) -> bool {
        (0..3).any(|a| {
            if self.neg[a] {
                b.min[a] > self.origin[a]
            } else {
                b.max[a] < self.origin[a]
            }
        })
    }

    /// Signed distances (scaled) of the p-vertex to the four planes, with the rounding margin
    /// added: a lane `< 0` proves the point set is outside that plane.
    #[inline(always)]
    fn plane_margin(&self, q: [F32x4; 3]) -> F32x4 {
        let px = self.n[0] * q[0];
        let py = self.n[1] * q[1];
        let pz = self.n[2] * q[2];
        let s = px + py + pz;
        let mag = px.abs() + py.abs() + pz.abs();
        s + mag * F32x4::splat(FRUSTUM_EPS) + F32x4::splat(TINY)
    }

    /// Plane / p-vertex test: true when no ray of the packet can touch the closed box `b`
    /// (the box is outside one of the four side planes, or behind the origin). Conservative:
    /// never culls a box that a ray of the set hits; NaN coordinates never cull.
    #[inline]
    pub fn cull_box(&self, b: &Aabb) -> bool {
        if self.behind(b) {
            return true;
        }
        let q = [0, 1, 2].map(|a| {
            F32x4::select(self.pmax[a], F32x4::splat(b.max[a]), F32x4::splat(b.min[a]))
                - F32x4::splat(self.origin[a])
        });
        self.plane_margin(q).cmplt(F32x4::splat(0.0)).any()
    }

    /// The 2D projected corner-ray test (notes §3.5): true when the box is behind the origin, or
    /// for some ordered pair of axes `(p, q)` every corner ray enters slab `p` after leaving
    /// slab `q`. Conservative for every ray in the corner rays' cone.
    #[inline]
    pub fn cull_box_projected(&self, b: &Aabb) -> bool {
        if self.behind(b) {
            return true;
        }
        let mut near = [0.0f32; 3];
        let mut far = [0.0f32; 3];
        let mut ad = [F32x4::splat(0.0); 3];
        for a in 0..3 {
            let (bn, bf) = if self.neg[a] {
                (b.max[a], b.min[a])
            } else {
                (b.min[a], b.max[a])
            };
            let flip = |x: f32| if self.neg[a] { -x } else { x };
            near[a] = flip(bn - self.origin[a]);
            far[a] = flip(bf - self.origin[a]);
            ad[a] = self.corner[a].abs();
        }
        let eps = F32x4::splat(FRUSTUM_EPS);
        let tiny = F32x4::splat(TINY);
        for (p, q) in [(0, 1), (1, 0), (1, 2), (2, 1), (2, 0), (0, 2)] {
            let lhs = F32x4::splat(near[p]) * ad[q];
            let rhs = F32x4::splat(far[q]) * ad[p];
            let diff = lhs - rhs;
            if diff.cmpgt((lhs.abs() + rhs.abs()) * eps + tiny).all() {
                return true;
            }
        }
        false
    }

    /// Inverse frustum culling at a split plane `x[axis] = pos` for a packet whose rays are
    /// live over `t_range = (t_lo, t_hi)` (the smallest entry and largest exit over the rays).
    /// Returns `(below, above)`: whether some ray can touch the closed half-space
    /// `x[axis] <= pos`, respectively `x[axis] >= pos`. Conservative; NaN gives `(true, true)`.
    #[inline]
    pub fn split_sides(&self, axis: usize, pos: f32, t_range: (f32, f32)) -> (bool, bool) {
        let (t_lo, t_hi) = t_range;
        let dp = pos - self.origin[axis];
        let a = dp * self.inv_min[axis];
        let b = dp * self.inv_max[axis];
        let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
        if lo.is_nan() || hi.is_nan() || t_lo.is_nan() || t_hi.is_nan() {
            return (true, true);
        }
        let lo = lo - (lo.abs() * FRUSTUM_EPS + TINY);
        let hi = hi + (hi.abs() * FRUSTUM_EPS + TINY);
        // Positive direction: a ray is below the plane for t <= t_split, above for t >= t_split.
        let first = t_lo <= hi;
        let second = t_hi >= lo;
        if self.neg[axis] {
            (second, first)
        } else {
            (first, second)
        }
    }

    /// True when all three vertices lie outside one side plane, or the triangle lies behind the
    /// origin: no ray of the packet can hit it. Conservative.
    #[inline]
    pub fn cull_triangle(&self, v0: Vec3A, v1: Vec3A, v2: Vec3A) -> bool {
        let zero = F32x4::splat(0.0);
        let out = |v: Vec3A| {
            let q = [0, 1, 2].map(|a| F32x4::splat(v[a] - self.origin[a]));
            self.plane_margin(q).cmplt(zero)
        };
        if (out(v0) & out(v1) & out(v2)).any() {
            return true;
        }
        let bb = Aabb::from_points([v0, v1, v2]);
        bb.is_valid() && self.behind(&bb)
    }

    /// **Inexact on purpose**: culls the box when none of the four corner rays hits it (t in
    /// `[0, inf)`). A box reached only by interior rays is wrongly culled; offered so that the
    /// error of this shortcut can be measured.
    #[inline]
    pub fn corner_only(&self, b: &Aabb) -> bool {
        let rays = self.corners().map(|d| Ray::new(self.origin, d));
        let r4 = Ray4::from_rays(&rays);
        let (hit, _, _) = slab4(&r4, b, r4.t_max4());
        hit.none()
    }
}
