//! Single-ray traversal of a tree built once in **object space** and placed in the world by an
//! affine transform per frame (a rigid instance of a two-level scene): the node boxes are met
//! by the ray transformed into object space, each box widened by a margin that covers every
//! rounding between the object-space boxes and the frame's world-space triangles, and the
//! leaves' triangles are tested **in world space**, with the untransformed ray and the frame's
//! own posed vertices, by the watertight kernel (Woop, Benthin, Wald 2013) every flat structure
//! uses. So a hit is bit for bit what the flat structures find; only the culling changed. The
//! margin and why an object-space triangle test cannot be exact: `docs/instances.md`.
//!
//! The widened slab test is the robust form of [`SlabRay::test`](super::node) (far distance
//! scaled by `1 + 2γ₃`, Ize 2013) on `[bmin − m, bmax + m]`.

use super::build::STACK;
use super::node::Node4;
use super::traverse::push_sorted;
use super::Bvh;
use crate::accel::Counters;
use crate::geom::is_degenerate;
use crate::geom::watertight::{intersect_f32, RayPre};
use crate::math::{Hit, Ray, ENTRY_PAD, SLAB_EXIT_SCALE};
use crate::scene::hit_filter::accept_hit;
use crate::scene::Frame;
use crate::simd::F32x4;

/// A traversal stack of [`Bvh::intersect_placed`], reused across its calls (it only reads
/// entries it wrote), so a ray through many instances fills no stack per instance.
pub(crate) type PlacedStack = [(u32, u32, f32); STACK];

/// A fresh [`PlacedStack`].
pub(crate) fn placed_stack() -> PlacedStack {
    [(0, 0, 0.0); STACK]
}

/// A world ray's object-space image for culling: origin, `1/d` and near-plane sides, the range
/// of the world ray (affine maps keep the ray parameter), and the box margin `m`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PlacedRay {
    o: [F32x4; 3],
    inv: [F32x4; 3],
    neg: [bool; 3],
    t_min: F32x4,
    m: F32x4,
}

impl PlacedRay {
    /// The object-space ray `origin + t·dir` (`t` over `[t_min, ..]`) with box margin `margin`.
    #[inline]
    pub(crate) fn new(origin: [f32; 3], dir: [f32; 3], t_min: f32, margin: f32) -> Self {
        let inv = dir.map(|d| 1.0 / d);
        Self {
            o: origin.map(F32x4::splat),
            inv: inv.map(F32x4::splat),
            neg: inv.map(f32::is_sign_negative),
            t_min: F32x4::splat(t_min),
            m: F32x4::splat(margin),
        }
    }

    /// The ray against the four widened boxes of `n` up to `t_max · ENTRY_PAD` (the closest
    /// hit so far, padded as in [`SlabRay::test`](super::node)): hit mask and entry distances.
    #[inline(always)]
    fn test(&self, n: &Node4, t_max: f32) -> (u32, F32x4) {
        let g = F32x4::splat(SLAB_EXIT_SCALE);
        let mut t0 = self.t_min;
        let mut t1 = F32x4::splat(t_max * ENTRY_PAD);
        for a in 0..3 {
            let lo = F32x4::from_array(n.bmin[a]) - self.m;
            let hi = F32x4::from_array(n.bmax[a]) + self.m;
            let (near, far) = if self.neg[a] { (hi, lo) } else { (lo, hi) };
            let tn = (near - self.o[a]) * self.inv[a];
            let tf = (far - self.o[a]) * self.inv[a];
            t0 = tn.max(t0);
            t1 = (tf * g).min(t1);
        }
        (t0.cmple(t1).bitmask(), t0)
    }
}

impl Bvh {
    /// Closest hit of the world ray `ray` (prepared as `pre`) among the tree's triangles, the
    /// tree being an object-space tree whose triangle `k` is the frame's triangle
    /// `first_tri + k` of mesh `mesh` (`(first_tri, mesh)`); nodes culled with `obj`.
    /// Updates `best` (and the range through it) only with hits closer by
    /// [`Hit::closer_than`]; hits carry the frame's triangle and mesh ids.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn intersect_placed(
        &self,
        world: &Frame,
        (first_tri, mesh): (u32, u32),
        obj: &PlacedRay,
        ray: &Ray,
        pre: &mut RayPre,
        best: &mut Option<Hit>,
        stack: &mut PlacedStack,
        s: &mut Counters,
    ) {
        if self.nodes.is_empty() {
            return;
        }
        let mut best_t = best.map_or(ray.t_max, |h| h.t.min(ray.t_max));
        let mut sp = 1usize;
        stack[0] = (0, 0, ray.t_min);
        while sp > 0 {
            sp -= 1;
            let (link, count, t) = stack[sp];
            if t > best_t * ENTRY_PAD {
                continue;
            }
            if count > 0 {
                crate::count!(s, cells += 1);
                crate::count!(s, tri_tests += count);
                for k in link as usize..(link + count) as usize {
                    let id = first_tri + self.ids[k];
                    let [a, b, c] = world.tri(id);
                    pre.t_max = best_t;
                    let h = intersect_f32(pre, a, b, c).filter(|_| !is_degenerate(a, b, c));
                    if let Some(h) =
                        h.filter(|_| accept_hit(world, id, [a, b, c], ray.origin, ray.dir))
                    {
                        let cand = h.hit(id, mesh);
                        if best.is_none_or(|b| cand.closer_than(&b)) {
                            best_t = cand.t;
                            *best = Some(cand);
                        }
                    }
                }
                continue;
            }
            crate::count!(s, steps += 1);
            let n = &self.nodes[link as usize];
            let (mask, t0) = obj.test(n, best_t);
            sp = push_sorted(stack, sp, n, mask & n.occupied(), t0.to_array());
        }
    }
}
