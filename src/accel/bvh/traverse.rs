//! Single-ray traversal of the 4-wide BVH: one 4-lane robust slab test per node
//! ([`SlabRay::test`]), children pushed far to near on a fixed stack, a popped entry skipped when
//! its entry distance lies beyond the closest hit so far by more than the slab test's and the
//! kernel's rounding (`t0 > t_best · ENTRY_PAD`, `docs/bvh.md`, "The entry pad": a triangle at
//! the same `t`, a tie at a shared vertex or edge, is still met, for the tie rule), leaves tested with the watertight kernel (Woop, Benthin, Wald 2013,
//! [`intersect_f32`]) and hits kept by [`Hit::closer_than`]; a hit on a triangle that is
//! degenerate in this frame ([`is_degenerate`]) is dropped, as the reference never hits one.

use super::build::STACK;
use super::node::SlabRay;
use super::Bvh;
use crate::accel::Counters;
use crate::geom::is_degenerate;
use crate::geom::watertight::{intersect_f32, RayPre};
use crate::math::{Hit, Ray, ENTRY_PAD};
use crate::scene::hit_filter::accept_hit;
use crate::scene::Frame;

/// A stack entry: link, leaf count (0: inner node), entry distance.
type Entry = (u32, u32, f32);

/// Stack sizes of the single-ray traversals below [`STACK`]: a tree whose
/// [`stack_need`](super::build::stack_need) fits one runs on a stack of that size, so a ray
/// initialises 32 or 64 entries instead of all 223 (a Fox ray: 3,337 → 689 instructions,
/// `docs/bvh.md`).
const SMALL_STACK: usize = 32;
const MID_STACK: usize = 64;

impl Bvh {
    /// The closest hit of `ray` among the tree's triangles (`frame` names the meshes).
    pub fn intersect(&self, frame: &Frame, ray: &Ray, s: &mut Counters) -> Option<Hit> {
        if !ray.is_valid() || self.nodes.is_empty() {
            return None;
        }
        if self.stack_need <= SMALL_STACK {
            self.closest::<SMALL_STACK>(frame, ray, s)
        } else if self.stack_need <= MID_STACK {
            self.closest::<MID_STACK>(frame, ray, s)
        } else {
            self.closest::<STACK>(frame, ray, s)
        }
    }

    /// True when some triangle of the tree meets `ray` within its range (any hit).
    pub fn occluded(&self, frame: &Frame, ray: &Ray, s: &mut Counters) -> bool {
        if !ray.is_valid() || self.nodes.is_empty() {
            return false;
        }
        if self.stack_need <= SMALL_STACK {
            self.any::<SMALL_STACK>(frame, ray, s)
        } else if self.stack_need <= MID_STACK {
            self.any::<MID_STACK>(frame, ray, s)
        } else {
            self.any::<STACK>(frame, ray, s)
        }
    }

    /// [`Bvh::intersect`] of a valid ray on a stack of `N ≥ stack_need` entries.
    fn closest<const N: usize>(&self, frame: &Frame, ray: &Ray, s: &mut Counters) -> Option<Hit> {
        crate::count!(s, rays += 1);
        let mut pre = RayPre::new(ray);
        let sr = SlabRay::new(ray);
        let mut best_t = ray.t_max;
        let mut best: Option<Hit> = None;
        let mut stack = [(0u32, 0u32, 0.0f32); N];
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
                let r = link as usize..(link + count) as usize;
                crate::count!(s, tri_tests += count);
                for k in r {
                    pre.t_max = best_t;
                    let [a, b, c] = self.verts[k];
                    // A triangle may be degenerate in this frame only (the tree is refitted):
                    // checked on a hit, as the reference never hits one.
                    if let Some(h) =
                        intersect_f32(&pre, a, b, c).filter(|_| !is_degenerate(a, b, c))
                    {
                        let cand = h.hit(self.ids[k], 0);
                        if !accept_hit(frame, cand.tri, [a, b, c], ray.origin, ray.dir) {
                            continue;
                        }
                        if best.is_none_or(|b| cand.closer_than(&b)) {
                            best_t = cand.t;
                            best = Some(cand);
                        }
                    }
                }
                continue;
            }
            crate::count!(s, steps += 1);
            let n = &self.nodes[link as usize];
            let (mask, t0) = sr.test(n, best_t);
            sp = push_sorted(&mut stack, sp, n, mask & n.occupied(), t0.to_array());
        }
        best.map(|h| Hit {
            mesh: frame.mesh_of(h.tri),
            ..h
        })
    }

    /// [`Bvh::occluded`] of a valid ray on a stack of `N ≥ stack_need` entries.
    fn any<const N: usize>(&self, frame: &Frame, ray: &Ray, s: &mut Counters) -> bool {
        crate::count!(s, rays += 1);
        let pre = RayPre::new(ray);
        let sr = SlabRay::new(ray);
        let mut stack = [(0u32, 0u32, 0.0f32); N];
        let mut sp = 1usize;
        while sp > 0 {
            sp -= 1;
            let (link, count, _) = stack[sp];
            if count > 0 {
                let r = link as usize..(link + count) as usize;
                for k in r {
                    let [a, b, c] = self.verts[k];
                    if intersect_f32(&pre, a, b, c).is_some()
                        && !is_degenerate(a, b, c)
                        && accept_hit(frame, self.ids[k], [a, b, c], ray.origin, ray.dir)
                    {
                        return true;
                    }
                }
                continue;
            }
            let n = &self.nodes[link as usize];
            let (mask, _) = sr.test(n, ray.t_max);
            let mut m = mask & n.occupied();
            while m != 0 {
                let j = m.trailing_zeros() as usize;
                m &= m - 1;
                stack[sp] = (n.link[j], n.count[j], 0.0);
                sp += 1;
            }
        }
        false
    }
}

/// Pushes the children of `n` in `mask` so that the nearest (smallest `t0`) is popped first;
/// returns the new stack size.
#[inline(always)]
pub(super) fn push_sorted(
    stack: &mut [Entry],
    mut sp: usize,
    n: &super::node::Node4,
    mut mask: u32,
    t0: [f32; 4],
) -> usize {
    let mut e = [(0u32, 0u32, 0.0f32); 4];
    let mut k = 0;
    while mask != 0 {
        let j = mask.trailing_zeros() as usize;
        mask &= mask - 1;
        // Insertion by decreasing t0 (the far child lands deepest).
        let item = (n.link[j], n.count[j], t0[j]);
        let mut i = k;
        while i > 0 && e[i - 1].2 < item.2 {
            e[i] = e[i - 1];
            i -= 1;
        }
        e[i] = item;
        k += 1;
    }
    stack[sp..sp + k].copy_from_slice(&e[..k]);
    sp += k;
    sp
}
