//! Two-level traversal of the space-time kd-tree (Günther et al. 2006, §4; lecture notes, "The
//! Two-Level Data Structure").
//!
//! Top level: every cluster's world box at the frame's time (8 transformed corners of its
//! rest-space root box) is tested and the clusters hit are visited in order of entry distance.
//! For a cluster, the ray is taken into rest space without renormalising the direction,
//! `o' = M⁻¹(o − b)`, `d' = M⁻¹d`, so that `o' + t·d' = M⁻¹(o + t·d − b)` and **t is the same
//! in both spaces** (computed from the f64 inverse, then rounded to f32). The cluster's kd-tree is
//! walked front to back with a *fat* ray of radius `δ = 4·10⁻⁶·(2‖o'‖∞ + 2R)` (`R` the largest
//! coordinate of the cluster's root box): a child is entered over the `t` where the ray lies
//! within `δ` of its half-space, which covers the rounding of the ray transform and of the
//! split-distance arithmetic, so no leaf holding the hit can be skipped. Leaf triangles are
//! tested **in world space** with the frame's positions and the watertight kernel, so a seam
//! between clusters is as watertight as a single mesh. A stacked node is skipped only when its
//! entry distance exceeds the best hit so far (strictly: equal-`t` ties still get the smaller
//! triangle index).

use super::build::KdTree;
use super::fit::Affine64;
use super::SpaceTimeScratch;
use crate::geom::watertight::{intersect_f32, RayPre};
use crate::math::{Aabb, Hit, Ray};
use crate::scene::Frame;
use glam::Vec3A;

/// Relative radius of the fat ray (see the module docs).
pub const FAT_REL: f32 = 4e-6;

/// A cluster's per-frame state.
#[derive(Clone, Copy, Debug)]
pub struct ClusterFrame {
    /// World box this frame (empty for an empty cluster).
    pub world: Aabb,
    /// World to rest space.
    pub inv: Affine64,
}

/// The closest hit of `ray` over `clusters` (trees and frame state in the same order).
pub fn intersect(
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
    s.mailbox = [u32::MAX; super::MAILBOX];
    s.mail_next = 0;
    // Top level: cluster boxes hit, ordered by entry.
    s.order.clear();
    for (c, cf) in frames.iter().enumerate() {
        if let Some((t0, _)) = cf.world.intersect_ray(ray) {
            s.order.push((t0, c as u32));
        }
    }
    crate::count!(s, steps += frames.len());
    s.order
        .sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut best: Option<Hit> = None;
    let mut i = 0;
    while i < s.order.len() {
        let (t0, c) = s.order[i];
        i += 1;
        if best.is_some_and(|b| t0 > b.t) {
            break;
        }
        let c = c as usize;
        traverse_cluster(
            &trees[c],
            &frames[c].inv,
            frame,
            ray,
            &pre,
            &mut best,
            s,
            any,
        );
        if any && best.is_some() {
            break;
        }
    }
    best
}

#[allow(clippy::too_many_arguments)]
#[inline]
fn traverse_cluster(
    tree: &KdTree,
    inv: &Affine64,
    frame: &Frame,
    ray: &Ray,
    pre: &RayPre,
    best: &mut Option<Hit>,
    s: &mut SpaceTimeScratch,
    any: bool,
) {
    let o = inv.apply(ray.origin.as_dvec3()).as_vec3a();
    let d = inv.apply_dir(ray.dir.as_dvec3()).as_vec3a();
    if !(o.is_finite() && d.is_finite()) || d == Vec3A::ZERO {
        return;
    }
    let r = tree
        .bounds
        .min
        .abs()
        .max(tree.bounds.max.abs())
        .max_element();
    let delta = FAT_REL * (2.0 * o.abs().max_element() + 2.0 * r);
    let root = Aabb::new(tree.bounds.min - delta, tree.bounds.max + delta);
    let t_max = best.map_or(ray.t_max, |b| b.t);
    let local = Ray {
        origin: o,
        dir: d,
        t_min: ray.t_min,
        t_max,
    };
    let Some((tn, tf)) = root.intersect_ray(&local) else {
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
            if s.mailbox.contains(&tri) {
                crate::count!(s, mailbox_hits += 1);
                continue;
            }
            s.mailbox[s.mail_next] = tri;
            s.mail_next = (s.mail_next + 1) % s.mailbox.len();
            crate::count!(s, tri_tests += 1);
            let [v0, v1, v2] = frame.tri(tri);
            let mut p = *pre;
            p.t_max = best.map_or(ray.t_max, |b| b.t);
            if let Some(h) = intersect_f32(&p, v0, v1, v2) {
                let hit = Hit {
                    t: h.t,
                    tri,
                    mesh: frame.mesh_of(tri),
                    u: h.u,
                    v: h.v,
                };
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
