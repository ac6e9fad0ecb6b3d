//! Tiles and 4-ray packets through the space-time kd-tree: the two-level traversal of Günther,
//! Friedrich, Wald, Seidel, Slusallek, "Ray Tracing Animated Scenes using Motion Decomposition"
//! (EG 2006, §4) with Wald-style packets (algorithms.md §3.2, §5.4).
//!
//! * **Top level per sub-tile**: the tile is cut into `SUB × SUB` sub-tiles; the frustum of a
//!   sub-tile's rays ([`Frustum::cull_box`], conservative) culls the clusters whose world box no
//!   ray of the sub-tile can touch, so a packet only slab-tests the survivors. The tile's common
//!   origin is taken into every cluster's rest space once per tile ([`LocalOrigin`], the same
//!   f64 arithmetic as the single-ray path, so the same bits).
//! * **Packets** of 2×2 rays visit the surviving clusters in order of their smallest entry; a
//!   lane joins a cluster only when its own entry `t0` does not exceed its best hit (the
//!   single-ray rule `t0 > t_hit ⇒ skip`). In the cluster, each lane carries its interval
//!   `[tn, tf]`; at a node the fat-ray split of the single-ray path is applied per lane,
//!   `t_a = (s − δ − o_a)/d_a`, `t_b = (s + δ − o_a)/d_a` (the origin is common, so only `1/d`
//!   is per lane), and a child is entered when **any** lane's interval in it is non-empty
//!   ("OR" decisions). Lanes need not share direction signs in rest space (the cluster's map can
//!   flip them): each lane's child intervals are computed from its own sign, and only the visit
//!   order follows the packet's first lane, which costs steps, never hits. A popped node is
//!   dropped for a lane when `tn > t_hit` (strict, as per ray).
//! * **Leaves**: each triangle is tested once per packet (a packet-wide mailbox) against *every*
//!   valid lane with [`intersect_tri4`] in world space at the frame's positions — bit for bit the
//!   scalar watertight test — with `t_max` the lane's best hit. Testing a lane that does not need
//!   the leaf only finds real hits, so the packet-wide mailbox cannot hide a triangle from a lane.
//!
//! Every lane therefore meets every triangle whose leaf its own fat ray reaches before its final
//! hit, as the single-ray traversal does, and keeps the minimum under [`Hit::closer_than`]: the
//! result equals [`super::traverse::intersect`] ray by ray (a test checks it bit for bit).

use super::build::KdTree;
use super::traverse::{sort_entries, ClusterFrame, Entry, LocalOrigin};
use super::SpaceTimeScratch;
use crate::accel::TileRays;
use crate::geom::is_degenerate;
use crate::geom::watertight::RayPre;
use crate::math::{Aabb, Hit, Ray, SLAB_EXIT_SCALE};
use crate::scene::Frame;
use crate::simd::{intersect_tri4, F32x4, Frustum, M32x4, RayPre4};
use glam::Vec3A;

/// Side of the sub-tiles whose frustum culls the clusters.
pub const SUB: usize = 8;

/// A cluster in a packet's top-level order.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PacketEntry {
    /// Smallest entry over the lanes that hit the cluster's world box.
    t: f32,
    cluster: u32,
    /// Entry per lane (meaningful where `hit` is set).
    entry: F32x4,
    hit: M32x4,
}

impl Entry for PacketEntry {
    #[inline]
    fn key(&self) -> (f32, u32) {
        (self.t, self.cluster)
    }
}

/// [`slab_entry`] (that is, [`Aabb::intersect_ray`](crate::math::Aabb::intersect_ray)) for four
/// rays from the common origin `o` with reciprocal directions `inv` per axis: per lane the same
/// operations in the same order (`max`/`min` with the candidate first, so a NaN candidate keeps
/// the interval as `f32::max`/`min` do). Returns `(hit, t_enter, t_exit)`.
#[inline(always)]
pub(crate) fn slab4_common(
    b: &Aabb,
    o: Vec3A,
    inv: &[F32x4; 3],
    t_min: F32x4,
    t_max: F32x4,
) -> (M32x4, F32x4, F32x4) {
    let g = F32x4::splat(SLAB_EXIT_SCALE);
    let (mut t0, mut t1) = (t_min, t_max);
    for a in 0..3 {
        let ta = F32x4::splat(b.min[a] - o[a]) * inv[a];
        let tb = F32x4::splat(b.max[a] - o[a]) * inv[a];
        t0 = ta.max(t0).min(tb.max(t0));
        t1 = (ta * g).min(t1).max((tb * g).min(t1));
    }
    (t0.cmple(t1), t0, t1)
}

/// Closest hits of a tile (see the module docs).
pub fn trace_tile(
    trees: &[KdTree],
    frames: &[ClusterFrame],
    frame: &Frame,
    tile: &TileRays,
    out: &mut [Option<Hit>],
    s: &mut SpaceTimeScratch,
) {
    let w = tile.width as usize;
    let h = (tile.height() as usize).min(out.len().checked_div(w).unwrap_or(0));
    // Every ray of the `w × h` rectangle is written by its packet.
    out[w * h..].fill(None);
    if w == 0 || h == 0 {
        return;
    }
    s.origins.clear();
    s.origins.extend(
        trees
            .iter()
            .zip(frames)
            .map(|(t, f)| LocalOrigin::new(t, f, tile.origin)),
    );
    for sy in (0..h).step_by(SUB) {
        let ey = (sy + SUB).min(h);
        for sx in (0..w).step_by(SUB) {
            let ex = (sx + SUB).min(w);
            s.dirs.clear();
            for y in sy..ey {
                s.dirs.extend_from_slice(&tile.dirs[y * w + sx..y * w + ex]);
            }
            let fr = Frustum::from_rays(tile.origin, &s.dirs);
            s.cands.clear();
            for (c, cf) in frames.iter().enumerate() {
                let culled = fr.as_ref().is_some_and(|f| f.cull_box(&cf.world));
                if !culled && s.origins[c].is_some() {
                    s.cands.push(c as u32);
                }
            }
            for py in (sy..ey).step_by(2) {
                for px in (sx..ex).step_by(2) {
                    let lane = |dx: usize, dy: usize| {
                        (px + dx < ex && py + dy < ey).then_some((py + dy) * w + px + dx)
                    };
                    let idx = [lane(0, 0), lane(1, 0), lane(0, 1), lane(1, 1)];
                    let hits = trace_packet(trees, frames, frame, tile, idx, s);
                    for (i, h) in idx.iter().zip(hits) {
                        if let Some(i) = *i {
                            out[i] = h;
                        }
                    }
                }
            }
        }
    }
}

/// The best hit's distance per lane, or the ray's upper bound.
#[inline]
fn best_t(best: &[Option<Hit>; 4], t_max: f32) -> F32x4 {
    F32x4::from_array(best.map(|b| b.map_or(t_max, |b| b.t)))
}

fn trace_packet(
    trees: &[KdTree],
    frames: &[ClusterFrame],
    frame: &Frame,
    tile: &TileRays,
    idx: [Option<usize>; 4],
    s: &mut SpaceTimeScratch,
) -> [Option<Hit>; 4] {
    let mut best = [None; 4];
    let mut valid = [false; 4];
    let mut dirs = [Vec3A::ZERO; 4];
    let mut first = None;
    for l in 0..4 {
        if let Some(i) = idx[l] {
            if tile.ray(i).is_valid() {
                (valid[l], dirs[l]) = (true, tile.dirs[i]);
                first.get_or_insert(l);
            }
        }
    }
    let Some(first) = first else {
        return best;
    };
    for l in 0..4 {
        if !valid[l] {
            dirs[l] = dirs[first];
        }
    }
    crate::count!(s, rays += valid.iter().filter(|&&v| v).count());
    let nvalid = valid.iter().filter(|&&v| v).count();
    let rays = dirs.map(|d| Ray::new(tile.origin, d).with_range(0.0, tile.t_max));
    let p4 = RayPre4::from_lanes(rays.map(|r| RayPre::new(&r)), valid);
    let vmask = M32x4::from_array(valid);
    let one = F32x4::splat(1.0);
    let inv = [0, 1, 2].map(|a| one / F32x4::from_array(dirs.map(|d| d[a])));
    let (t_min, inf) = (F32x4::splat(0.0), F32x4::splat(f32::INFINITY));
    let t_max = F32x4::splat(tile.t_max);
    s.clear_mailbox();
    // Top level: the sub-tile's clusters, ordered by the packet's smallest entry.
    s.order4.clear();
    for &c in &s.cands {
        let (hit, entry, _) =
            slab4_common(&frames[c as usize].world, tile.origin, &inv, t_min, t_max);
        let hit = hit & vmask;
        if hit.any() {
            s.order4.push(PacketEntry {
                t: F32x4::select(hit, entry, inf).hmin(),
                cluster: c,
                entry,
                hit,
            });
        }
    }
    crate::count!(s, steps += s.cands.len() * nvalid);
    sort_entries(&mut s.order4);
    for k in 0..s.order4.len() {
        let PacketEntry {
            cluster,
            entry,
            hit,
            ..
        } = s.order4[k];
        let c = cluster as usize;
        let Some(lo) = s.origins[c] else {
            continue;
        };
        // A lane joins unless the cluster starts beyond its best hit (the single-ray rule).
        let bt = best_t(&best, tile.t_max);
        let mut alive = hit.andnot(entry.cmpgt(bt)).to_array();
        let cf = &frames[c];
        let mut local = [Vec3A::ONE; 4];
        for l in 0..4 {
            if alive[l] {
                match lo.local_dir(&cf.inv, dirs[l]) {
                    Some(d) => local[l] = d,
                    None => alive[l] = false,
                }
            }
        }
        let d = [0, 1, 2].map(|a| F32x4::from_array(local.map(|v| v[a])));
        let linv = d.map(|x| one / x);
        let (rhit, tn, tf) = slab4_common(&lo.root, lo.o, &linv, t_min, bt);
        let live = rhit & M32x4::from_array(alive);
        if live.none() {
            continue;
        }
        let lead = local[live.bitmask().trailing_zeros() as usize];
        let lanes = Lanes { d, inv: linv, lead };
        traverse_cluster4(
            &trees[c],
            &lo,
            &lanes,
            (F32x4::select(live, tn, inf), F32x4::select(live, tf, -inf)),
            frame,
            &p4,
            tile.t_max,
            nvalid,
            &mut best,
            s,
        );
    }
    best
}

/// Rest-space directions of a packet's lanes in a cluster.
struct Lanes {
    d: [F32x4; 3],
    /// `1/d` per axis.
    inv: [F32x4; 3],
    /// The first participating lane's direction: it orders the children.
    lead: Vec3A,
}

#[allow(clippy::too_many_arguments)]
fn traverse_cluster4(
    tree: &KdTree,
    lo: &LocalOrigin,
    lanes: &Lanes,
    root: (F32x4, F32x4),
    frame: &Frame,
    p4: &RayPre4,
    t_max: f32,
    nvalid: usize,
    best: &mut [Option<Hit>; 4],
    s: &mut SpaceTimeScratch,
) {
    let _ = nvalid; // read by the counters only (feature `stats`)
    let (o, delta) = (lo.o, lo.delta);
    let inv = lanes.inv;
    let zero = F32x4::splat(0.0);
    let pos = lanes.d.map(|d| d.cmpgt(zero));
    let neg = lanes.d.map(|d| d.cmplt(zero));
    let flat = [0, 1, 2].map(|a| !(pos[a] | neg[a]));
    let (inf, ninf) = (F32x4::splat(f32::INFINITY), F32x4::splat(f32::NEG_INFINITY));
    let mut bt = best_t(best, t_max);
    s.stack4.clear();
    let mut cur = Some((0u32, root.0, root.1));
    loop {
        let (node, tn, tf) = match cur.take() {
            Some(x) => x,
            None => match s.stack4.pop() {
                Some(x) => x,
                None => return,
            },
        };
        let act = tn.cmple(tf).andnot(tn.cmpgt(bt));
        if act.none() {
            continue;
        }
        let (mut node, mut tn, mut tf) = (
            node as usize,
            F32x4::select(act, tn, inf),
            F32x4::select(act, tf, ninf),
        );
        // Descend to a leaf.
        loop {
            crate::count!(s, steps += tn.cmple(tf).bitmask().count_ones() as usize);
            let n = tree.nodes[node];
            if n.is_leaf() {
                break;
            }
            let a = n.axis();
            let sp = n.split();
            let (l, r) = (n.child() as usize, n.child() as usize + 1);
            let oa = o[a];
            let ta = F32x4::splat(sp - delta - oa) * inv[a];
            let tb = F32x4::splat(sp + delta - oa) * inv[a];
            // Per lane, the single-ray intervals: `max`/`min` with the candidate first, so a
            // NaN candidate keeps the interval (as `f32::max`/`min` do).
            let mut l_tn = F32x4::select(neg[a], tb.max(tn), tn);
            let l_tf = F32x4::select(pos[a], tb.min(tf), tf);
            let mut r_tn = F32x4::select(pos[a], ta.max(tn), tn);
            let r_tf = F32x4::select(neg[a], ta.min(tf), tf);
            // Lanes parallel to the plane keep a child iff the origin is within `δ` of its side.
            let (left_ok, right_ok) = (oa <= sp + delta, oa >= sp - delta);
            if !left_ok {
                l_tn = F32x4::select(flat[a], inf, l_tn);
            }
            if !right_ok {
                r_tn = F32x4::select(flat[a], inf, r_tn);
            }
            let lm: M32x4 = l_tn.cmple(l_tf);
            let rm: M32x4 = r_tn.cmple(r_tf);
            let da = lanes.lead[a];
            let left_first = da > 0.0 || (da == 0.0 && oa <= sp);
            let (near, far) = if left_first {
                ((l, lm, l_tn, l_tf), (r, rm, r_tn, r_tf))
            } else {
                ((r, rm, r_tn, r_tf), (l, lm, l_tn, l_tf))
            };
            match (near.1.any(), far.1.any()) {
                (true, true) => {
                    s.stack4.push((far.0 as u32, far.2, far.3));
                    (node, tn, tf) = (near.0, near.2, near.3);
                }
                (true, false) => (node, tn, tf) = (near.0, near.2, near.3),
                (false, true) => (node, tn, tf) = (far.0, far.2, far.3),
                (false, false) => {
                    node = usize::MAX;
                    break;
                }
            }
        }
        if node == usize::MAX {
            continue;
        }
        crate::count!(s, cells += 1);
        for &tri in tree.leaf_refs(&tree.nodes[node]) {
            if s.seen(tri) {
                continue;
            }
            crate::count!(s, tri_tests += nvalid);
            let [v0, v1, v2] = frame.tri(tri);
            let (hit, t, u, v) = intersect_tri4(p4, v0, v1, v2, bt);
            // A triangle can be degenerate at this frame only: checked on a hit (rare).
            if hit.none() || is_degenerate(v0, v1, v2) {
                continue;
            }
            let (t, u, v) = (t.to_array(), u.to_array(), v.to_array());
            for l in 0..4 {
                if !hit.lane(l) {
                    continue;
                }
                let h = Hit {
                    t: t[l],
                    tri,
                    mesh: frame.mesh_of(tri),
                    u: u[l],
                    v: v[l],
                };
                if best[l].is_none_or(|b| h.closer_than(&b)) {
                    best[l] = Some(h);
                }
            }
            bt = best_t(best, t_max);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accel::spacetime::traverse::slab_entry;

    /// The 4-lane slab test against its scalar twin, lane by lane: same hits, same entry and exit
    /// values (zeros compare equal whatever their sign).
    #[test]
    fn slab4_common_equals_scalar() {
        let mut rng = crate::scene::procedural::Rng::new(5);
        let mut r = || rng.range(-2.0, 2.0);
        let mut hits = 0;
        for i in 0..3000 {
            let (a, b) = (Vec3A::new(r(), r(), r()), Vec3A::new(r(), r(), r()));
            let bx = if i % 13 == 0 {
                Aabb::EMPTY
            } else {
                Aabb::new(a.min(b), a.max(b))
            };
            let mut o = Vec3A::new(r(), r(), r()) * 3.0;
            if i % 9 == 0 && bx.is_valid() {
                o[i % 3] = bx.max[i % 3];
            }
            let dirs = [0, 1, 2, 3].map(|l| {
                let mut d = Vec3A::new(r(), r(), r());
                if (i + l) % 5 == 0 {
                    d[l % 3] = if l % 2 == 0 { 0.0 } else { -0.0 };
                }
                d
            });
            let t_max = [2.0, f32::INFINITY, 0.5, 7.0][i % 4];
            let inv = [0, 1, 2].map(|a| F32x4::splat(1.0) / F32x4::from_array(dirs.map(|d| d[a])));
            let (h, t0, t1) = slab4_common(&bx, o, &inv, F32x4::splat(0.0), F32x4::splat(t_max));
            for (l, &dir) in dirs.iter().enumerate() {
                let ray = Ray::new(o, dir).with_range(0.0, t_max);
                let want = bx.intersect_ray(&ray);
                assert_eq!(slab_entry(&bx, &ray, ray.inv_dir()), want.map(|w| w.0));
                assert_eq!(h.lane(l), want.is_some(), "box {bx:?} ray {ray:?}");
                if let Some((w0, w1)) = want {
                    assert_eq!((t0.lane(l), t1.lane(l)), (w0, w1), "box {bx:?} ray {ray:?}");
                    hits += 1;
                }
            }
        }
        assert!(hits > 1000, "only {hits} hits");
    }
}
