//! Two-level traversal of the space-time kd-tree (Günther et al. 2006, §4; lecture notes, "The
//! Two-Level Data Structure").
//!
//! Top level (single rays): every cluster's world box at the frame's time (8 transformed corners
//! of its rest-space root box) is slab-tested with the ray's reciprocal direction computed once,
//! and the clusters hit are visited in order of entry distance. Tiles cull the clusters per
//! sub-tile with the sub-tile's frustum first ([`super::packet`]).
//! For a cluster, the ray is taken into rest space without renormalising the direction,
//! `o' = M⁻¹(o − b)`, `d' = M⁻¹d`, so that `o' + t·d' = M⁻¹(o + t·d − b)` and **t is the same
//! in both spaces** (computed from the f64 inverse, then rounded to f32). The cluster's kd-tree is
//! walked front to back with a *fat* ray of radius `δ = 4·10⁻⁶·(2‖o'‖∞ + 2R)` (`R` the largest
//! coordinate of the cluster's root box): a child is entered over the `t` where the ray lies
//! within `δ` of its half-space, which covers the rounding of the ray transform and of the
//! split-distance arithmetic, so no leaf holding the hit can be skipped; between sampled frames
//! `δ` grows by the cluster's widening `ε(t)` ([`ClusterFrame::slack`], [`super`] module docs). Leaf triangles are
//! tested **in world space** with the frame's positions and the watertight kernel, so a seam
//! between clusters is as watertight as a single mesh. A stacked node is skipped only when its
//! entry distance exceeds the best hit so far (strictly: equal-`t` ties still get the smaller
//! triangle index).

use super::build::KdTree;
use super::fit::Affine64;
use super::SpaceTimeScratch;
use crate::geom::is_degenerate;
use crate::geom::watertight::{intersect_f32, RayPre};
use crate::math::{Aabb, Hit, Ray};
use crate::scene::hit_filter::accept_hit;
use crate::scene::Frame;
use glam::Vec3A;

/// Relative radius of the fat ray (see the module docs).
pub(crate) const FAT_REL: f32 = 4e-6;

/// A cluster's per-frame state.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ClusterFrame {
    /// World box this frame (empty for an empty cluster).
    pub world: Aabb,
    /// World to rest space.
    pub inv: Affine64,
    /// Widening `ε` of the fat ray between sampled frames (0 at a sampled time; see the
    /// module docs of [`super`]).
    pub slack: f32,
}

/// The closest hit of `ray` over `clusters` (trees and frame state in the same order).
pub(crate) fn intersect(
    trees: &[KdTree],
    frames: &[ClusterFrame],
    frame: &Frame,
    ray: &Ray,
    s: &mut SpaceTimeScratch,
    any: bool,
) -> Option<Hit> {
    if !ray.is_valid() {
        return None;
    }
    crate::count!(s, rays += 1);
    let pre = RayPre::new(ray);
    s.clear_mailbox();
    // Top level: cluster boxes hit, ordered by entry.
    let inv_dir = ray.inv_dir();
    s.order.clear();
    for (c, cf) in frames.iter().enumerate() {
        if let Some(t0) = slab_entry(&cf.world, ray, inv_dir) {
            s.order.push((t0, c as u32));
        }
    }
    crate::count!(s, steps += frames.len());
    sort_entries(&mut s.order);
    let mut best: Option<Hit> = None;
    let mut i = 0;
    while i < s.order.len() {
        let (t0, c) = s.order[i];
        i += 1;
        if best.is_some_and(|b| t0 > b.t) {
            break;
        }
        let c = c as usize;
        let Some(lo) = LocalOrigin::new(&trees[c], &frames[c], ray.origin) else {
            continue;
        };
        let Some(d) = lo.local_dir(&frames[c].inv, ray.dir) else {
            continue;
        };
        traverse_cluster(&trees[c], &lo, d, frame, ray, &pre, &mut best, s, any);
        if any && best.is_some() {
            break;
        }
    }
    best
}

/// Entry distance of `ray` into `b`: [`Aabb::intersect_ray`]'s arithmetic (same bits) with the
/// reciprocal direction computed once per ray; `ray` must be valid.
#[inline(always)]
pub(crate) fn slab_entry(b: &Aabb, ray: &Ray, inv: Vec3A) -> Option<f32> {
    let mut t0 = ray.t_min;
    let mut t1 = ray.t_max;
    let g = crate::math::SLAB_EXIT_SCALE;
    for a in 0..3 {
        let ta = (b.min[a] - ray.origin[a]) * inv[a];
        let tb = (b.max[a] - ray.origin[a]) * inv[a];
        t0 = ta.max(t0).min(tb.max(t0));
        t1 = (ta * g).min(t1).max((tb * g).min(t1));
    }
    (t0 <= t1).then_some(t0)
}

/// Sorts `(entry, cluster)` pairs by entry, then cluster (insertion sort: the lists are short).
#[inline]
pub(crate) fn sort_entries<E: Entry>(v: &mut [E]) {
    for i in 1..v.len() {
        let x = v[i];
        let mut j = i;
        while j > 0 && v[j - 1].key() > x.key() {
            v[j] = v[j - 1];
            j -= 1;
        }
        v[j] = x;
    }
}

/// An element of a top-level order: `(entry distance, cluster)`.
pub(crate) trait Entry: Copy {
    fn key(&self) -> (f32, u32);
}

impl Entry for (f32, u32) {
    #[inline]
    fn key(&self) -> (f32, u32) {
        *self
    }
}

/// A ray origin taken into a cluster's rest space, with the fat-ray radius and the fattened root
/// box: shared by every ray from that origin (a tile's rays).
#[derive(Clone, Copy, Debug)]
pub(crate) struct LocalOrigin {
    /// `M⁻¹(o − b)`, computed in f64 and rounded.
    pub o: Vec3A,
    /// The fat-ray radius `δ`.
    pub delta: f32,
    /// The cluster's root box grown by `δ`.
    pub root: Aabb,
}

impl LocalOrigin {
    /// `None` when the transformed origin is not finite.
    #[inline]
    pub(crate) fn new(tree: &KdTree, cf: &ClusterFrame, origin: Vec3A) -> Option<Self> {
        let o = cf.inv.apply(origin.as_dvec3()).as_vec3a();
        if !o.is_finite() {
            return None;
        }
        let r = tree
            .bounds
            .min
            .abs()
            .max(tree.bounds.max.abs())
            .max_element();
        let delta = FAT_REL * (2.0 * o.abs().max_element() + 2.0 * r) + cf.slack;
        let root = Aabb::new(tree.bounds.min - delta, tree.bounds.max + delta);
        Some(Self { o, delta, root })
    }

    /// `M⁻¹d` in f64, rounded; `None` when not finite or zero.
    #[inline]
    pub(crate) fn local_dir(&self, inv: &Affine64, dir: Vec3A) -> Option<Vec3A> {
        let d = inv.apply_dir(dir.as_dvec3()).as_vec3a();
        (d.is_finite() && d != Vec3A::ZERO).then_some(d)
    }
}

#[allow(clippy::too_many_arguments)]
#[inline]
fn traverse_cluster(
    tree: &KdTree,
    lo: &LocalOrigin,
    d: Vec3A,
    frame: &Frame,
    ray: &Ray,
    pre: &RayPre,
    best: &mut Option<Hit>,
    s: &mut SpaceTimeScratch,
    any: bool,
) {
    let (o, delta) = (lo.o, lo.delta);
    let t_max = best.map_or(ray.t_max, |b| b.t);
    let local = Ray {
        origin: o,
        dir: d,
        t_min: ray.t_min,
        t_max,
    };
    let Some((tn, tf)) = lo.root.intersect_ray(&local) else {
        return;
    };
    let inv_d = local.inv_dir();
    s.stack.clear();
    let mut cur = Some((0usize, tn, tf));
    loop {
        let (mut node, mut tn, mut tf) = match cur.take() {
            Some(x) => x,
            None => match s.stack.pop() {
                Some(x) => x,
                None => return,
            },
        };
        if best.is_some_and(|b| tn > b.t) {
            continue;
        }
        // Descend to a leaf.
        loop {
            crate::count!(s, steps += 1);
            let n = tree.nodes[node];
            if n.is_leaf() {
                break;
            }
            let a = n.axis();
            let sp = n.split();
            let (l, r) = (n.child() as usize, n.child() as usize + 1);
            let (oa, da) = (o[a], d[a]);
            let (left, right);
            if da == 0.0 {
                left = (oa <= sp + delta).then_some((tn, tf));
                right = (oa >= sp - delta).then_some((tn, tf));
            } else {
                let ta = (sp - delta - oa) * inv_d[a];
                let tb = (sp + delta - oa) * inv_d[a];
                let (li, ri) = if da > 0.0 {
                    ((tn, tf.min(tb)), (tn.max(ta), tf))
                } else {
                    ((tn.max(tb), tf), (tn, tf.min(ta)))
                };
                left = (li.0 <= li.1).then_some(li);
                right = (ri.0 <= ri.1).then_some(ri);
            }
            let (near, far) = if da > 0.0 || (da == 0.0 && oa <= sp) {
                ((l, left), (r, right))
            } else {
                ((r, right), (l, left))
            };
            match (near.1, far.1) {
                (Some(ni), Some(fi)) => {
                    s.stack.push((far.0, fi.0, fi.1));
                    (node, tn, tf) = (near.0, ni.0, ni.1);
                }
                (Some(ni), None) => (node, tn, tf) = (near.0, ni.0, ni.1),
                (None, Some(fi)) => (node, tn, tf) = (far.0, fi.0, fi.1),
                (None, None) => {
                    node = usize::MAX;
                    break;
                }
            }
        }
        if node == usize::MAX {
            continue;
        }
        let _ = tf;
        crate::count!(s, cells += 1);
        for &tri in tree.leaf_refs(&tree.nodes[node]) {
            if s.seen(tri) {
                continue;
            }
            crate::count!(s, tri_tests += 1);
            let [v0, v1, v2] = frame.tri(tri);
            let mut p = *pre;
            p.t_max = best.map_or(ray.t_max, |b| b.t);
            // Degenerate at this frame (the reference skips it): checked on a hit only.
            let h = intersect_f32(&p, v0, v1, v2).filter(|_| !is_degenerate(v0, v1, v2));
            if let Some(h) = h.filter(|_| accept_hit(frame, tri, [v0, v1, v2], ray.origin, ray.dir))
            {
                let hit = h.hit(tri, frame.mesh_of(tri));
                if best.is_none_or(|b| hit.closer_than(&b)) {
                    *best = Some(hit);
                    if any {
                        return;
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `slab_entry` is `Aabb::intersect_ray`'s entry, bit for bit, including axis-parallel rays,
    /// rays in a face plane, zero-size boxes and empty boxes.
    #[test]
    fn slab_entry_equals_intersect_ray() {
        let mut rng = crate::scene::procedural::Rng::new(11);
        let mut r = || rng.range(-2.0, 2.0);
        let mut boxes = vec![Aabb::EMPTY, Aabb::new(Vec3A::ZERO, Vec3A::ZERO)];
        for _ in 0..200 {
            let (a, b) = (Vec3A::new(r(), r(), r()), Vec3A::new(r(), r(), r()));
            boxes.push(Aabb::new(a.min(b), a.max(b)));
        }
        let mut n = 0;
        for i in 0..4000 {
            let b = boxes[i % boxes.len()];
            let o = Vec3A::new(r(), r(), r()) * 3.0;
            let mut d = Vec3A::new(r(), r(), r());
            if i % 2 == 0 && b.is_valid() {
                d = (b.min + b.max) * 0.5 - o + d * 0.2;
            }
            if i % 5 == 0 {
                d[i % 3] = 0.0;
            }
            if i % 7 == 0 {
                d[(i + 1) % 3] = -0.0;
            }
            let mut o = o;
            if i % 11 == 0 && b.is_valid() {
                o[i % 3] = b.min[i % 3];
            }
            let ray = Ray::new(o, d).with_range(0.0, if i % 3 == 0 { 2.0 } else { f32::INFINITY });
            if !ray.is_valid() {
                continue;
            }
            let want = b.intersect_ray(&ray).map(|x| x.0.to_bits());
            let got = slab_entry(&b, &ray, ray.inv_dir()).map(f32::to_bits);
            assert_eq!(got, want, "box {b:?} ray {ray:?}");
            n += want.is_some() as usize;
        }
        assert!(n > 200, "only {n} hits");
    }
}
