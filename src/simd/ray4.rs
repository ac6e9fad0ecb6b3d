//! Four-ray packets: the SoA layout, the robust 4-ray slab test and the 4-ray × 1-triangle
//! watertight test.
//!
//! * Slab test: Tavian Barnes, "Fast, Branchless Ray/Bounding Box Intersections, Part 3:
//!   Boundaries" (2022), inclusive form
//!   `t0 = min(max(ta, t0), max(tb, t0))`, `t1 = max(min(ta·g, t1), min(tb·g, t1))`,
//!   hit iff `t0 <= t1`, with the exit scale `g = 1 + 2γ(3)` of pbrt-v4 / Ize (JCGT 2013) and
//!   `1/±0 = ±inf` classifying signed zeros (Williams et al., JGT 2005). It mirrors
//!   [`Aabb::intersect_ray`] lane by lane.
//! * Triangle test: Woop, Benthin, Wald, "Watertight Ray/Triangle Intersection", JCGT 2(1) 2013,
//!   evaluated lane-parallel with exactly the operation order of
//!   [`geom::watertight::intersect_f32`](crate::geom::watertight::intersect_f32), including its
//!   f64 fallback ([`edge_functions_f64`]) for lanes with an exactly zero edge function.

use super::shear::Shear4;
use super::{F32x4, M32x4};
use crate::geom::watertight::{edge_functions_f64, RayPre};
use crate::math::{Aabb, Ray, SLAB_EXIT_SCALE};
use glam::Vec3A;

/// Four rays in structure-of-arrays layout: origins, directions, reciprocal directions
/// (`1/±0 = ±inf`), ranges and an active mask. Invalid rays (see [`Ray::is_valid`]) are inactive.
/// The lane-type accessors ([`Ray4::o4`], [`Ray4::inv_d4`], …) give the SIMD view.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(16))]
pub struct Ray4 {
    /// Origins, one array per axis.
    pub o: [[f32; 4]; 3],
    /// Directions, one array per axis.
    pub d: [[f32; 4]; 3],
    /// Reciprocal directions, one array per axis.
    pub inv_d: [[f32; 4]; 3],
    /// Near ends of the ranges.
    pub t_min: [f32; 4],
    /// Far ends of the ranges.
    pub t_max: [f32; 4],
    /// Lanes that hold a ray.
    pub active: [bool; 4],
}

/// An inactive filler lane (never hits).
const DEAD: Ray = Ray {
    origin: Vec3A::ZERO,
    dir: Vec3A::ZERO,
    t_min: 0.0,
    t_max: -1.0,
};

impl Ray4 {
    /// Packs four rays; invalid ones become inactive lanes.
    #[inline]
    pub fn from_rays(rays: &[Ray; 4]) -> Self {
        let mut r = Self {
            o: [[0.0; 4]; 3],
            d: [[0.0; 4]; 3],
            inv_d: [[0.0; 4]; 3],
            t_min: [0.0; 4],
            t_max: [0.0; 4],
            active: [false; 4],
        };
        for (i, ray) in rays.iter().enumerate() {
            for a in 0..3 {
                r.o[a][i] = ray.origin[a];
                r.d[a][i] = ray.dir[a];
            }
            r.t_min[i] = ray.t_min;
            r.t_max[i] = ray.t_max;
            r.active[i] = ray.is_valid();
        }
        // `Ray::inv_dir` lane-parallel (an IEEE division, so the same bits).
        for a in 0..3 {
            r.inv_d[a] = (F32x4::splat(1.0) / F32x4::from_array(r.d[a])).to_array();
        }
        r
    }

    /// Packs up to four rays (extra rays are ignored); missing lanes are inactive.
    pub fn from_slice(rays: &[Ray]) -> Self {
        let mut four = [DEAD; 4];
        for (dst, src) in four.iter_mut().zip(rays) {
            *dst = *src;
        }
        let mut r = Self::from_rays(&four);
        for i in rays.len().min(4)..4 {
            r.active[i] = false;
        }
        r
    }

    /// Lane `i` as a single ray.
    #[inline]
    pub fn lane(&self, i: usize) -> Ray {
        Ray {
            origin: Vec3A::new(self.o[0][i], self.o[1][i], self.o[2][i]),
            dir: Vec3A::new(self.d[0][i], self.d[1][i], self.d[2][i]),
            t_min: self.t_min[i],
            t_max: self.t_max[i],
        }
    }

    /// True when lane `i` is active.
    #[inline]
    pub fn is_active(&self, i: usize) -> bool {
        self.active[i]
    }

    /// Origin component `axis` of the four lanes.
    #[inline(always)]
    pub fn o4(&self, axis: usize) -> F32x4 {
        F32x4::from_array(self.o[axis])
    }

    /// Direction component `axis` of the four lanes.
    #[inline(always)]
    pub fn d4(&self, axis: usize) -> F32x4 {
        F32x4::from_array(self.d[axis])
    }

    /// Reciprocal direction component `axis` of the four lanes.
    #[inline(always)]
    pub fn inv_d4(&self, axis: usize) -> F32x4 {
        F32x4::from_array(self.inv_d[axis])
    }

    /// `t_min` of the four lanes.
    #[inline(always)]
    pub fn t_min4(&self) -> F32x4 {
        F32x4::from_array(self.t_min)
    }

    /// `t_max` of the four lanes.
    #[inline(always)]
    pub fn t_max4(&self) -> F32x4 {
        F32x4::from_array(self.t_max)
    }

    /// The active lanes as a mask.
    #[inline(always)]
    pub fn active4(&self) -> M32x4 {
        M32x4::from_array(self.active)
    }

    /// The direction signs shared by all active lanes, classified by the sign of `1/d`
    /// (`-0` is negative), or `None` when the lanes disagree on some axis or none is active.
    pub fn common_signs(&self) -> Option<PacketSigns> {
        let mut neg = [false; 3];
        let mut seen = false;
        for i in (0..4).filter(|&i| self.active[i]) {
            let n = [0, 1, 2].map(|a| self.inv_d[a][i].is_sign_negative());
            if seen && n != neg {
                return None;
            }
            neg = n;
            seen = true;
        }
        seen.then_some(PacketSigns { neg })
    }
}

/// Direction signs shared by every ray of a packet (`neg[a]`: `1/d[a] < 0`, so `-0` counts as
/// negative). With them the slab test picks near and far planes once per packet
/// (Williams et al. 2005: `near = bounds[sign]`, `far = bounds[1 - sign]`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PacketSigns {
    /// Per axis: the direction is negative (of `1/d`, so `-0` counts).
    pub neg: [bool; 3],
}

impl PacketSigns {
    /// Near and far plane coordinates of `b` on `axis` for these signs.
    #[inline(always)]
    pub fn near_far(&self, b: &Aabb, axis: usize) -> (f32, f32) {
        if self.neg[axis] {
            (b.max[axis], b.min[axis])
        } else {
            (b.min[axis], b.max[axis])
        }
    }
}

/// Robust 4-ray slab test against `b`, using `t_max` (not `rays.t_max`) as the per-lane upper
/// bound. Returns `(hit, t_near, t_far)`; `hit` is false in inactive lanes.
///
/// Per lane this equals [`Aabb::intersect_ray`] of `rays.lane(i).with_range(t_min, t_max[i])`:
/// the same mask bit for bit, and `t_near`/`t_far` equal as values (`==`), on every input where
/// `t_min` and `t_max` are not NaN (an invalid ray is inactive anyway). Only the sign of a zero
/// `t` may differ, because Rust leaves `f32::max(-0.0, 0.0)` unspecified. NaN from `0·inf` (origin
/// on a slab plane, zero direction component) is swallowed because the running interval is the
/// second operand of every `min`/`max` (SSE semantics return it); the scalar twin gets the same
/// answer from minNum semantics, so the result is the same for all axis orders.
#[inline(always)]
pub fn slab4(rays: &Ray4, b: &Aabb, t_max: F32x4) -> (M32x4, F32x4, F32x4) {
    let g = F32x4::splat(SLAB_EXIT_SCALE);
    let mut t0 = rays.t_min4();
    let mut t1 = t_max;
    for a in 0..3 {
        let o = rays.o4(a);
        let inv = rays.inv_d4(a);
        let ta = (F32x4::splat(b.min[a]) - o) * inv;
        let tb = (F32x4::splat(b.max[a]) - o) * inv;
        t0 = ta.max(t0).min(tb.max(t0));
        t1 = (ta * g).min(t1).max((tb * g).min(t1));
    }
    (t0.cmple(t1) & rays.active4(), t0, t1)
}

/// [`slab4`] with the near/far planes chosen once from the packet's shared direction signs
/// (`signs` must be [`Ray4::common_signs`] of `rays`): `t0 = max(t_near, t0)`,
/// `t1 = min(t_far·g, t1)`, two operations per axis fewer.
///
/// Equal to [`slab4`] (mask and values) for every valid box (`min <= max` on each axis). For an
/// inverted box it misses, whereas the scalar test treats it as the box with the bounds swapped.
#[inline(always)]
pub fn slab4_signs(
    rays: &Ray4,
    b: &Aabb,
    t_max: F32x4,
    signs: &PacketSigns,
) -> (M32x4, F32x4, F32x4) {
    let g = F32x4::splat(SLAB_EXIT_SCALE);
    let mut t0 = rays.t_min4();
    let mut t1 = t_max;
    for a in 0..3 {
        let (near, far) = signs.near_far(b, a);
        let o = rays.o4(a);
        let inv = rays.inv_d4(a);
        let tn = (F32x4::splat(near) - o) * inv;
        let tf = (F32x4::splat(far) - o) * inv;
        t0 = tn.max(t0);
        t1 = (tf * g).min(t1);
    }
    (t0.cmple(t1) & rays.active4(), t0, t1)
}

/// Four directions in SoA form (`[x, y, z]` lanes) and the lanes whose direction is valid for a
/// ray (finite and non-zero, as [`Ray::is_valid`] asks of a direction), lane-parallel.
#[inline(always)]
pub fn dirs_soa(d: &[Vec3A; 4]) -> ([F32x4; 3], M32x4) {
    let dx = F32x4::new(d[0].x, d[1].x, d[2].x, d[3].x);
    let dy = F32x4::new(d[0].y, d[1].y, d[2].y, d[3].y);
    let dz = F32x4::new(d[0].z, d[1].z, d[2].z, d[3].z);
    let zero = F32x4::splat(0.0);
    let valid = (dx.is_finite() & dy.is_finite() & dz.is_finite())
        .andnot(dx.cmpeq(zero) & dy.cmpeq(zero) & dz.cmpeq(zero));
    ([dx, dy, dz], valid)
}

/// Per-packet precomputation of the watertight test: for each lane what [`RayPre`] holds for that
/// lane (dominant axis `kz`, `kx`/`ky` in winding order, shear `sx, sy, sz`), in SoA form,
/// computed lane-parallel ([`RayPre4::from_soa`]): the axis choice compares `|d|` exactly as
/// `axes` does, and the three divisions are IEEE-exact, so every lane holds the bits of the
/// scalar [`RayPre::new`].
///
/// **Mixed dominant axes** are handled by a per-lane permutation: when the active lanes do not
/// all share `(kx, ky, kz)`, each vertex component is picked per lane with two `select`s
/// (precomputed axis masks) instead of one broadcast. Both paths give the same bits.
#[derive(Clone, Copy, Debug)]
pub struct RayPre4 {
    org: [F32x4; 3],
    /// `org` permuted to `(kx, ky, kz)` when `uniform` (else equal to `org`).
    org_p: [F32x4; 3],
    sx: F32x4,
    sy: F32x4,
    sz: F32x4,
    t_min: F32x4,
    active: M32x4,
    /// `Some((kx, ky, kz))` when all active lanes share the permutation.
    uniform: Option<(usize, usize, usize)>,
    /// `sel[j][a]`: lanes whose j-th permuted axis (kx, ky, kz) is world axis `a` (a = 0, 1).
    sel: [[M32x4; 2]; 3],
}

impl Default for RayPre4 {
    /// A packet with no active lane (never hits).
    fn default() -> Self {
        let z = F32x4::splat(0.0);
        let f = M32x4::splat(false);
        Self {
            org: [z; 3],
            org_p: [z; 3],
            sx: z,
            sy: z,
            sz: z,
            t_min: z,
            active: f,
            uniform: Some((0, 1, 2)),
            sel: [[f; 2]; 3],
        }
    }
}

/// The winding-order permutation `(kx, ky, kz)` of [`axes`](crate::geom::watertight::axes) for dominant axis `kz` and the sign
/// of `d[kz]`.
#[inline(always)]
fn perm_of(kz: usize, neg: bool) -> (usize, usize, usize) {
    let (kx, ky) = ((kz + 1) % 3, (kz + 2) % 3);
    if neg {
        (ky, kx, kz)
    } else {
        (kx, ky, kz)
    }
}

impl RayPre4 {
    /// Precomputes the four lanes of `rays` exactly as [`RayPre::new`] does per ray.
    #[inline]
    pub fn new(rays: &Ray4) -> Self {
        Self::from_soa(
            [rays.o4(0), rays.o4(1), rays.o4(2)],
            [rays.d4(0), rays.d4(1), rays.d4(2)],
            rays.t_min4(),
            rays.active4(),
        )
    }

    /// Precomputes the rays `origin + t·dirs[i]`, `t ≥ 0`, of the first `lanes` directions (the
    /// others, and invalid directions, are inactive). `origin` must be finite.
    #[inline]
    pub fn from_dirs(origin: Vec3A, dirs: &[Vec3A; 4], lanes: usize) -> Self {
        let (d, valid) = dirs_soa(dirs);
        let act = M32x4::from_bits(valid.bitmask() & ((1u32 << lanes.min(4)) - 1));
        let o = [
            F32x4::splat(origin.x),
            F32x4::splat(origin.y),
            F32x4::splat(origin.z),
        ];
        Self::from_soa(o, d, F32x4::splat(0.0), act)
    }

    /// Precomputes four rays given as SoA origins `o`, directions `d`, `t_min` and the active
    /// lanes, lane-parallel: per active lane the same bits as [`RayPre::new`] (see the type's
    /// docs); inactive lanes hold unspecified values and never hit.
    #[inline]
    pub fn from_soa(o: [F32x4; 3], d: [F32x4; 3], t_min: F32x4, active: M32x4) -> Self {
        let Shear4 {
            z0,
            z1,
            neg,
            dz,
            dx,
            dy,
        } = Shear4::new(d);
        let z2 = !(z0 | z1);
        let pos = !neg;
        let act = active.bitmask();
        let (b0, b1, b2, bn) = (
            z0.bitmask() & act,
            z1.bitmask() & act,
            z2.bitmask() & act,
            neg.bitmask() & act,
        );
        let uniform = if act == 0 {
            Some((0, 1, 2))
        } else if bn == 0 || bn == act {
            let n = bn != 0;
            [b0, b1, b2]
                .iter()
                .position(|&b| b == act)
                .map(|kz| perm_of(kz, n))
        } else {
            None
        };
        // Per-lane permutation masks: kx = (kz+1)%3 and ky = (kz+2)%3, swapped when d[kz] < 0.
        let sel = [
            [(z1 & neg) | (z2 & pos), (z0 & pos) | (z2 & neg)],
            [(z1 & pos) | (z2 & neg), (z0 & neg) | (z2 & pos)],
            [z0, z1],
        ];
        Self {
            org: o,
            org_p: uniform.map_or(o, |q| permute3(o, q)),
            sx: dx / dz,
            sy: dy / dz,
            sz: F32x4::splat(1.0) / dz,
            t_min,
            active,
            uniform,
            sel,
        }
    }

    /// Builds the packet from per-lane [`RayPre`]s (as [`RayPre::new`] gives them) and the
    /// active lanes.
    pub fn from_lanes(lanes: [RayPre; 4], active: [bool; 4]) -> Self {
        let f = |g: fn(&RayPre) -> f32| {
            F32x4::new(g(&lanes[0]), g(&lanes[1]), g(&lanes[2]), g(&lanes[3]))
        };
        let mut uniform = None;
        let mut mixed = false;
        for i in (0..4).filter(|&i| active[i]) {
            let k = (lanes[i].kx, lanes[i].ky, lanes[i].kz);
            match uniform {
                None => uniform = Some(k),
                Some(u) if u != k => mixed = true,
                _ => {}
            }
        }
        let perm = |i: usize| [lanes[i].kx, lanes[i].ky, lanes[i].kz];
        let sel = [0, 1, 2]
            .map(|j| [0, 1].map(|a| M32x4::from_array([0, 1, 2, 3].map(|i| perm(i)[j] == a))));
        let org = [f(|p| p.org.x), f(|p| p.org.y), f(|p| p.org.z)];
        let uniform = if mixed {
            None
        } else {
            uniform.or(Some((0, 1, 2)))
        };
        Self {
            org,
            org_p: uniform.map_or(org, |q| permute3(org, q)),
            sx: f(|p| p.sx),
            sy: f(|p| p.sy),
            sz: f(|p| p.sz),
            t_min: f(|p| p.t_min),
            active: M32x4::from_array(active),
            uniform,
            sel,
        }
    }

    /// The scalar precomputation of lane `i` (its `t_max` is `+inf`: the packet keeps upper
    /// bounds per call).
    pub fn lane(&self, i: usize) -> RayPre {
        let axis = |m: [M32x4; 2]| {
            if m[0].lane(i) {
                0
            } else if m[1].lane(i) {
                1
            } else {
                2
            }
        };
        RayPre {
            org: Vec3A::new(
                self.org[0].lane(i),
                self.org[1].lane(i),
                self.org[2].lane(i),
            ),
            kx: axis(self.sel[0]),
            ky: axis(self.sel[1]),
            kz: axis(self.sel[2]),
            sx: self.sx.lane(i),
            sy: self.sy.lane(i),
            sz: self.sz.lane(i),
            t_min: self.t_min.lane(i),
            t_max: f32::INFINITY,
        }
    }

    /// True when the active lanes share one axis permutation (the fast path).
    pub fn is_uniform(&self) -> bool {
        self.uniform.is_some()
    }

    /// The permutation `(kx, ky, kz)` all active lanes share, if they do.
    pub fn permutation(&self) -> Option<(usize, usize, usize)> {
        self.uniform
    }

    /// `v - org` permuted into (kx, ky, kz) per lane.
    #[inline(always)]
    fn rel(&self, v: Vec3A) -> [F32x4; 3] {
        let w = [
            F32x4::splat(v.x) - self.org[0],
            F32x4::splat(v.y) - self.org[1],
            F32x4::splat(v.z) - self.org[2],
        ];
        match self.uniform {
            Some(p) => permute3(w, p),
            None => [0, 1, 2].map(|j| {
                F32x4::select(
                    self.sel[j][0],
                    w[0],
                    F32x4::select(self.sel[j][1], w[1], w[2]),
                )
            }),
        }
    }
}

/// `[w[p.0], w[p.1], w[p.2]]` with constant indices per permutation (a runtime index would go
/// through memory; callgrind counted 17 instructions per vertex for it).
#[inline(always)]
fn permute3<T: Copy>(w: [T; 3], p: (usize, usize, usize)) -> [T; 3] {
    match p {
        (0, 1, 2) => [w[0], w[1], w[2]],
        (1, 0, 2) => [w[1], w[0], w[2]],
        (1, 2, 0) => [w[1], w[2], w[0]],
        (2, 1, 0) => [w[2], w[1], w[0]],
        (2, 0, 1) => [w[2], w[0], w[1]],
        (0, 2, 1) => [w[0], w[2], w[1]],
        _ => [w[p.0], w[p.1], w[p.2]],
    }
}

/// Watertight test of four rays against one triangle, `t_max` per lane replacing the rays'
/// upper bound. Returns `(hit, t, u, v)`; lanes where `hit` is false hold unspecified values.
///
/// Per lane, bit for bit equal to [`intersect_f32`](crate::geom::watertight::intersect_f32) with
/// `RayPre { t_max: t_max[i], ..RayPre::new(&rays.lane(i)) }` (hit, and the bits of t, u, v):
/// same operations in the same order, no FMA contraction, and lanes with an exactly zero edge
/// function recompute all three edge functions with the same `edge_functions_f64`.
#[inline(always)]
pub fn intersect_tri4(
    p: &RayPre4,
    v0: Vec3A,
    v1: Vec3A,
    v2: Vec3A,
    t_max: F32x4,
) -> (M32x4, F32x4, F32x4, F32x4) {
    tri4_rel(p, [p.rel(v0), p.rel(v1), p.rel(v2)], t_max)
}

/// A triangle's vertices permuted once to a packet's `(kx, ky, kz)`, for
/// [`intersect_tri4_permuted`] on every 4-ray group that shares the permutation.
#[derive(Clone, Copy, Debug)]
pub struct PermutedTri([[f32; 3]; 3]);

impl PermutedTri {
    /// `v0, v1, v2` permuted to `perm` (as [`RayPre4::permutation`] gives it).
    #[inline(always)]
    pub fn new(v: &[Vec3A; 3], perm: (usize, usize, usize)) -> Self {
        Self(v.map(|x| permute3(x.to_array(), perm)))
    }
}

/// [`intersect_tri4`] with the vertex permutation hoisted out: `tri` must be permuted to
/// `p.permutation()` (which must be `Some`). The same operations on the same values, so the same
/// bits; for callers that test one triangle against many 4-ray groups of one permutation.
#[inline(always)]
pub fn intersect_tri4_permuted(
    p: &RayPre4,
    tri: &PermutedTri,
    t_max: F32x4,
) -> (M32x4, F32x4, F32x4, F32x4) {
    debug_assert!(p.uniform.is_some());
    tri4_rel(p, SharedTri::new(p, tri).0, t_max)
}

/// A triangle permuted to a packet's `(kx, ky, kz)` *and* taken relative to the packet's common
/// origin once, for [`intersect_tri4_shared`] on every 4-ray group of a packet whose active lanes
/// all share one origin and one permutation (primary rays of a tile): the nine broadcasts and
/// subtractions of [`intersect_tri4_permuted`] are then done once per triangle, not per group.
#[derive(Clone, Copy, Debug)]
pub struct SharedTri([[F32x4; 3]; 3]);

impl SharedTri {
    /// `tri` relative to the origin of `p`'s lanes (`p.permutation()` must be `Some`).
    #[inline(always)]
    pub fn new(p: &RayPre4, tri: &PermutedTri) -> Self {
        let rel = |v: &[f32; 3]| {
            [
                F32x4::splat(v[0]) - p.org_p[0],
                F32x4::splat(v[1]) - p.org_p[1],
                F32x4::splat(v[2]) - p.org_p[2],
            ]
        };
        Self([rel(&tri.0[0]), rel(&tri.0[1]), rel(&tri.0[2])])
    }
}

/// [`intersect_tri4_permuted`] on a [`SharedTri`] built from a group whose active lanes have the
/// same origin and permutation as `p`'s active lanes: the same operations on the same values,
/// so the same bits in every active lane (inactive lanes never hit).
#[inline(always)]
pub fn intersect_tri4_shared(
    p: &RayPre4,
    tri: &SharedTri,
    t_max: F32x4,
) -> (M32x4, F32x4, F32x4, F32x4) {
    debug_assert!(p.uniform.is_some());
    tri4_rel(p, tri.0, t_max)
}

/// The body of the 4-ray watertight test on vertices already relative to the origins and
/// permuted to `(kx, ky, kz)` per lane.
#[inline(always)]
fn tri4_rel(p: &RayPre4, rel: [[F32x4; 3]; 3], t_max: F32x4) -> (M32x4, F32x4, F32x4, F32x4) {
    let [[a_x, a_y, a_z], [b_x, b_y, b_z], [c_x, c_y, c_z]] = rel;
    let ax = a_x - p.sx * a_z;
    let ay = a_y - p.sy * a_z;
    let bx = b_x - p.sx * b_z;
    let by = b_y - p.sy * b_z;
    let cx = c_x - p.sx * c_z;
    let cy = c_y - p.sy * c_z;
    let mut u = cx * by - cy * bx;
    let mut v = ax * cy - ay * cx;
    let mut w = bx * ay - by * ax;
    let zero = F32x4::splat(0.0);
    let fallback = (u.cmpeq(zero) | v.cmpeq(zero) | w.cmpeq(zero)) & p.active;
    if fallback.any() {
        (u, v, w) = fallback_lanes(fallback, [ax, ay, bx, by, cx, cy], u, v, w);
    }
    let neg = u.cmplt(zero) | v.cmplt(zero) | w.cmplt(zero);
    let pos = u.cmpgt(zero) | v.cmpgt(zero) | w.cmpgt(zero);
    let det = u + v + w;
    let inside = p.active.andnot(neg & pos).andnot(det.cmpeq(zero));
    if inside.none() {
        // Most (ray packet, triangle) pairs end here, before the division.
        return (inside, det, det, det);
    }
    let t_scaled = u * (p.sz * a_z) + v * (p.sz * b_z) + w * (p.sz * c_z);
    let rcp = F32x4::splat(1.0) / det;
    let t = t_scaled * rcp;
    let bu = v * rcp;
    let bv = w * rcp;
    let ok = inside & t.cmpge(p.t_min) & t.cmple(t_max) & t.is_finite() & (bu + bv).is_finite();
    (ok, t, bu, bv)
}

/// Replaces `u, v, w` in the `lanes` by the f64 recomputation of the scalar kernel.
#[cold]
#[inline(never)]
fn fallback_lanes(
    lanes: M32x4,
    e: [F32x4; 6],
    u: F32x4,
    v: F32x4,
    w: F32x4,
) -> (F32x4, F32x4, F32x4) {
    let e = e.map(F32x4::to_array);
    let (mut u, mut v, mut w) = (u.to_array(), v.to_array(), w.to_array());
    for i in 0..4 {
        if lanes.lane(i) {
            (u[i], v[i], w[i]) =
                edge_functions_f64(e[0][i], e[1][i], e[2][i], e[3][i], e[4][i], e[5][i]);
        }
    }
    (
        F32x4::from_array(u),
        F32x4::from_array(v),
        F32x4::from_array(w),
    )
}
