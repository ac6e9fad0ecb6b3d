//! kd-tree ray traversal: single rays and 4-ray packets (docs/algorithms.md §3.2; Wald's thesis
//! packet traversal with "OR" decisions over the packet).
//!
//! Per inner node the ray's interval `[t0, t1]` is cut at `t_split = (split − o_a) · (1/d_a)`;
//! the near child (chosen by the **sign bit** of `1/d_a`, so `−0` is classified like `−inf`)
//! is visited when `t0 <= t_split`, the far child when `t1 >= t_split`, front to back with a
//! fixed-size stack and early exit once the closest hit lies inside the current cell. `t_split`
//! is widened by its rounding bound `2·γ(3)` on both sides so that rounding never skips a cell;
//! a ray lying in the split plane (`t_split = 0·inf = NaN`) visits both children with its whole
//! interval. Hits are accepted with the tie rule of [`Hit::closer_than`].

use super::build::MAX_DEPTH;
use super::node::KdTree;
use crate::accel::Counters;
use crate::geom::watertight::{intersect_f32, RayPre};
use crate::math::{gamma, Hit, Ray};
use crate::scene::hit_filter::{accept_hit, keep_lanes};
use crate::scene::Frame;
use crate::simd::{intersect_tri4, F32x4, Ray4, RayPre4};

/// Relative rounding bound of a computed `t_split` (three roundings, doubled).
const SPLIT_PAD: f32 = 2.0 * gamma(3);

pub(super) const STACK: usize = MAX_DEPTH as usize + 2;

/// `(lo, hi)` around a computed `t_split`: the true value lies inside; NaN gives the whole line.
#[inline(always)]
pub(super) fn split_band(ts: f32) -> (f32, f32) {
    if ts.is_nan() {
        return (f32::NEG_INFINITY, f32::INFINITY);
    }
    let a = ts * (1.0 - SPLIT_PAD);
    let b = ts * (1.0 + SPLIT_PAD);
    (a.min(b), a.max(b))
}

/// The direction octant of lane `l` (bit `k` set when `1/d_k` is negative, so `-0` counts as
/// negative, Williams et al. 2005).
#[inline]
pub(super) fn lane_octant(rays: &Ray4, l: usize) -> u8 {
    (0..3)
        .map(|k| (rays.inv_d[k][l].is_sign_negative() as u8) << k)
        .sum()
}

/// The lanes grouped by octant (`u8::MAX` marks a lane to skip): one mask per distinct octant,
/// in order of first lane. Mixed-sign packets are traced as these sub-packets.
pub(super) fn octant_groups(octant: &[u8; 4]) -> impl Iterator<Item = [bool; 4]> + '_ {
    (0..4).filter_map(move |i| {
        let o = octant[i];
        (o != u8::MAX && !octant[..i].contains(&o))
            .then(|| std::array::from_fn(|j| j >= i && octant[j] == o))
    })
}

/// Tests `ray` (precomputed in `pre`) against the triangles of a leaf, keeping the closest.
#[inline(always)]
fn leaf_hits(frame: &Frame, refs: &[u32], pre: &RayPre, ray: &Ray, best: &mut Option<Hit>) {
    let mut p = *pre;
    for &tri in refs {
        p.t_max = best.map_or(ray.t_max, |h| h.t);
        let [a, b, c] = frame.tri(tri);
        let h = intersect_f32(&p, a, b, c);
        if let Some(h) = h.filter(|_| accept_hit(frame, tri, [a, b, c], ray.origin, ray.dir)) {
            let cand = h.hit(tri, 0);
            if best.is_none_or(|b| cand.closer_than(&b)) {
                *best = Some(cand);
            }
        }
    }
}

/// The packet version of [`leaf_hits`] for the `testing` lanes: one 4-wide watertight test per
/// triangle ([`intersect_tri4`], bit-exact with the scalar kernel lane by lane).
#[inline(always)]
fn leaf_hits4(
    frame: &Frame,
    refs: &[u32],
    pre: &RayPre4,
    rays: &Ray4,
    testing: [bool; 4],
    best: &mut [Option<Hit>; 4],
) {
    let mut tmax = [0.0f32; 4];
    for i in 0..4 {
        tmax[i] = best[i].map_or(rays.t_max[i], |h| h.t);
    }
    let mut tmax4 = F32x4::from_array(tmax);
    for &tri in refs {
        let [a, b, c] = frame.tri(tri);
        let (hit, t, u, v) = intersect_tri4(pre, a, b, c, tmax4);
        let mut m = hit.bitmask();
        if m == 0 {
            continue;
        }
        m = keep_lanes(frame, tri, [a, b, c], m, |i| {
            let r = rays.lane(i);
            (r.origin, r.dir)
        });
        let (t, u, v) = (t.to_array(), u.to_array(), v.to_array());
        let mut changed = false;
        while m != 0 {
            let i = m.trailing_zeros() as usize;
            m &= m - 1;
            if !testing[i] {
                continue;
            }
            let cand = Hit {
                t: t[i],
                tri,
                mesh: 0,
                u: u[i],
                v: v[i],
            };
            if best[i].is_none_or(|b| cand.closer_than(&b)) {
                best[i] = Some(cand);
                tmax[i] = t[i];
                changed = true;
            }
        }
        if changed {
            tmax4 = F32x4::from_array(tmax);
        }
    }
}

impl KdTree {
    /// Closest hit of `ray` among the tree's triangles of `frame` (the tree must have been built
    /// over `TrianglePrims(frame)` or `TriangleBoxPrims(frame)`).
    pub fn intersect(&self, frame: &Frame, ray: &Ray, s: &mut Counters) -> Option<Hit> {
        if !ray.is_valid() || self.nodes.is_empty() {
            return None;
        }
        crate::count!(s, rays += 1);
        let (t0, t1) = self.bounds.intersect_ray(ray)?;
        self.intersect_from(frame, ray, 0, t0, t1, s)
    }

    /// Closest hit of `ray` traversing from node `start` with the ray's interval `[t0, t1]` in
    /// that node's voxel (the entry point of frustum traversal, or the root).
    pub(super) fn intersect_from(
        &self,
        frame: &Frame,
        ray: &Ray,
        start: u32,
        mut t0: f32,
        mut t1: f32,
        s: &mut Counters,
    ) -> Option<Hit> {
        let pre = RayPre::new(ray);
        let inv = ray.inv_dir();
        let o = ray.origin;
        let neg = [
            inv.x.is_sign_negative() as u32,
            inv.y.is_sign_negative() as u32,
            inv.z.is_sign_negative() as u32,
        ];
        let mut stack = [(0u32, 0.0f32, 0.0f32); STACK];
        let mut sp = 0usize;
        let mut node = start;
        let mut best: Option<Hit> = None;
        loop {
            let mut n = self.nodes[node as usize];
            while !n.is_leaf() {
                crate::count!(s, steps += 1);
                let a = n.axis();
                let ts = (n.split() - o[a]) * inv[a];
                let (lo, hi) = split_band(ts);
                let near = n.child() + neg[a];
                let far = n.child() + 1 - neg[a];
                let need_near = t0 <= hi;
                let need_far = t1 >= lo;
                if need_near && need_far && sp < STACK {
                    stack[sp] = (far, t0.max(lo), t1);
                    sp += 1;
                    node = near;
                    t1 = t1.min(hi);
                } else if need_near {
                    node = near;
                    t1 = t1.min(hi);
                } else {
                    node = far;
                    t0 = t0.max(lo);
                }
                n = self.nodes[node as usize];
            }
            crate::count!(s, cells += 1);
            let refs = self.leaf_refs(&n);
            crate::count!(s, tri_tests += refs.len());
            leaf_hits(frame, refs, &pre, ray, &mut best);
            if best.is_some_and(|h| h.t <= t1) {
                break;
            }
            // Pop the next cell that can still hold a closer hit.
            loop {
                if sp == 0 {
                    return best.map(|h| with_mesh(frame, h));
                }
                sp -= 1;
                let (nn, a, b) = stack[sp];
                if best.is_none_or(|h| h.t >= a) {
                    node = nn;
                    t0 = a;
                    t1 = b;
                    break;
                }
            }
        }
        best.map(|h| with_mesh(frame, h))
    }

    /// Closest hits of a 4-ray packet. Lanes are grouped by direction-sign octant and each
    /// group is traced as one packet (mixed-sign packets are split, never traced with a
    /// wrong near/far order).
    pub fn intersect4(&self, frame: &Frame, rays: &Ray4, s: &mut Counters) -> [Option<Hit>; 4] {
        let mut out = [None; 4];
        if self.nodes.is_empty() {
            return out;
        }
        let mut octant = [u8::MAX; 4];
        let mut t0 = [0.0f32; 4];
        let mut t1 = [0.0f32; 4];
        for i in 0..4 {
            if !rays.is_active(i) {
                continue;
            }
            let r = rays.lane(i);
            if !r.is_valid() {
                continue;
            }
            crate::count!(s, rays += 1);
            if let Some((a, b)) = self.bounds.intersect_ray(&r) {
                t0[i] = a;
                t1[i] = b;
                octant[i] = lane_octant(rays, i);
            }
        }
        for active in octant_groups(&octant) {
            if active.iter().filter(|&&x| x).count() < 4 {
                crate::count!(s, fallbacks += 1);
            }
            self.packet_from(frame, rays, 0, t0, t1, active, &mut out, s);
        }
        out
    }

    /// Packet traversal from node `start` for the `active` lanes of `rays`, which must share
    /// direction signs; `t0`, `t1` are the lanes' intervals in `start`'s voxel. Writes the
    /// closest hits of the active lanes into `out`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn packet_from(
        &self,
        frame: &Frame,
        rays: &Ray4,
        start: u32,
        mut t0: [f32; 4],
        mut t1: [f32; 4],
        active: [bool; 4],
        out: &mut [Option<Hit>; 4],
        s: &mut Counters,
    ) {
        let Some(lead) = active.iter().position(|&a| a) else {
            return;
        };
        let neg = [0, 1, 2].map(|k| rays.inv_d[k][lead].is_sign_negative() as u32);
        let pre4 = RayPre4::new(rays);
        let mut live = active;
        let mut best: [Option<Hit>; 4] = [None; 4];
        let mut stack = [(0u32, [0.0f32; 4], [0.0f32; 4]); STACK];
        let mut sp = 0usize;
        let mut node = start;
        'outer: loop {
            let mut n = self.nodes[node as usize];
            while !n.is_leaf() {
                crate::count!(s, steps += 1);
                let a = n.axis();
                let split = n.split();
                let mut lo = [0.0f32; 4];
                let mut hi = [0.0f32; 4];
                let (mut any_near, mut any_far) = (false, false);
                for i in 0..4 {
                    let ts = (split - rays.o[a][i]) * rays.inv_d[a][i];
                    (lo[i], hi[i]) = split_band(ts);
                    let act = live[i] && t0[i] <= t1[i];
                    any_near |= act && t0[i] <= hi[i];
                    any_far |= act && t1[i] >= lo[i];
                }
                let near = n.child() + neg[a];
                let far = n.child() + 1 - neg[a];
                if any_near && any_far && sp < STACK {
                    let mut ft0 = [0.0f32; 4];
                    let ft1 = t1;
                    for i in 0..4 {
                        ft0[i] = t0[i].max(lo[i]);
                        t1[i] = t1[i].min(hi[i]);
                    }
                    stack[sp] = (far, ft0, ft1);
                    sp += 1;
                    node = near;
                } else if any_near || !any_far {
                    for i in 0..4 {
                        t1[i] = t1[i].min(hi[i]);
                    }
                    node = near;
                } else {
                    for i in 0..4 {
                        t0[i] = t0[i].max(lo[i]);
                    }
                    node = far;
                }
                n = self.nodes[node as usize];
            }
            crate::count!(s, cells += 1);
            let refs = self.leaf_refs(&n);
            let testing: [bool; 4] = std::array::from_fn(|i| live[i] && t0[i] <= t1[i]);
            let lanes = testing.iter().filter(|&&x| x).count();
            crate::count!(s, tri_tests += refs.len() * lanes);
            if lanes > 0 {
                leaf_hits4(frame, refs, &pre4, rays, testing, &mut best);
            }
            let mut all_done = true;
            for i in 0..4 {
                if !live[i] {
                    continue;
                }
                if testing[i] && best[i].is_some_and(|h| h.t <= t1[i]) {
                    live[i] = false;
                    continue;
                }
                all_done = false;
            }
            if all_done {
                break;
            }
            loop {
                if sp == 0 {
                    break 'outer;
                }
                sp -= 1;
                let (nn, a, b) = stack[sp];
                let useful =
                    (0..4).any(|i| live[i] && a[i] <= b[i] && best[i].is_none_or(|h| h.t >= a[i]));
                if useful {
                    node = nn;
                    t0 = a;
                    t1 = b;
                    break;
                }
            }
        }
        for i in 0..4 {
            if active[i] {
                out[i] = best[i].map(|h| with_mesh(frame, h));
            }
        }
    }
}

#[inline(always)]
fn with_mesh(frame: &Frame, mut h: Hit) -> Hit {
    h.mesh = frame.mesh_of(h.tri);
    h
}
