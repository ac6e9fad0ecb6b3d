//! Tiles and 4-ray packets through the space-time kd-tree: the two-level traversal of Günther,
//! Friedrich, Wald, Seidel, Slusallek, "Ray Tracing Animated Scenes using Motion Decomposition"
//! (EG 2006, §4) with Wald-style packets (docs/algorithms.md §3.2, §5.4).
//!
//! * **Top level per sub-tile**: the tile is cut into `SUB × SUB` sub-tiles; the interval beam
//!   of a sub-tile's directions (`world_beam`: per axis `[min 1/d, max 1/d]` from the
//!   componentwise direction bounds, no per-ray division; the plane [`Frustum`] of its rays when
//!   an axis changes sign) culls the clusters whose world box no ray of the sub-tile can touch,
//!   so a packet only slab-tests the survivors. The tile's common origin is taken into every
//!   cluster's rest space once per tile ([`LocalOrigin`], the same f64 arithmetic as the
//!   single-ray path, so the same bits).
//! * **Frustum inside each cluster tree** (inverse frustum culling and entry points, Reshetov,
//!   Soupikov, Hurley, "Multi-level ray tracing algorithm", SIGGRAPH 2005, as the per-frame
//!   kd-tree's `trace_tile_frustum`): the ray map to rest space is affine with a common origin,
//!   so the sub-tile's rays are a beam there too, bounded by transforming the direction box
//!   conservatively (`rest_beam`). The beam culls the cluster when it misses the tree's
//!   `δ`-grown root, else the entry-point search (`entry_point`) descends while exactly one
//!   child's **`δ`-grown** voxel survives (the fat ray's widening, `δ + ε` between samples), and
//!   the packets start there, each lane with its slab interval in the grown entry voxel.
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
//! Every lane therefore meets every triangle whose leaf holds a point its own fat ray passes
//! before its final hit — the leaves culled or skipped above the entry point hold none — as the
//! single-ray traversal does, and keeps the minimum under [`Hit::closer_than`]: the result equals
//! [`super::traverse::intersect`] ray by ray (tests check it bit for bit).

use super::build::KdTree;
use super::fit::Affine64;
use super::traverse::{sort_entries, ClusterFrame, Entry, LocalOrigin};
use super::SpaceTimeScratch;
use crate::accel::kdtree::{split_voxel, Beam};
use crate::accel::TileRays;
use crate::geom::is_degenerate;
use crate::geom::watertight::RayPre;
use crate::math::{Aabb, Hit, Ray, SLAB_EXIT_SCALE};
use crate::scene::hit_filter::keep_lanes;
use crate::scene::Frame;
use crate::simd::{intersect_tri4, F32x4, Frustum, M32x4, RayPre4};
use glam::Vec3A;

/// Side of the sub-tiles whose beam culls the clusters and finds their entry points.
/// 16 took the fewest instructions of 8, 16 and 32 (docs/experiments.md#spacetime-sub-tiles).
pub(crate) const SUB: usize = 16;

/// Where a sub-tile's packets start in a cluster's tree: node `node` with its voxel grown by the
/// fat-ray radius `δ` (the box whose slab gives each lane's starting interval).
#[derive(Clone, Copy, Debug)]
pub(crate) struct SubTileEntry {
    cluster: u32,
    node: u32,
    fat_voxel: Aabb,
}

/// A cluster in a packet's top-level order.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PacketEntry {
    /// Smallest entry over the lanes that hit the cluster's world box.
    t: f32,
    cluster: u32,
    /// Index of the cluster's [`SubTileEntry`] in the sub-tile's list.
    slot: u32,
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
pub(crate) fn trace_tile(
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
            // World-space cull of the clusters: the interval beam of the sub-tile's directions
            // (no per-ray work), or the plane frustum of its rays when some axis changes sign.
            let bounds = dir_bounds(tile, (sx, sy, ex, ey));
            let beam = bounds.and_then(|(lo, hi)| world_beam(lo, hi, tile.origin, tile.t_max));
            let fr = if beam.is_none() {
                s.dirs.clear();
                for y in sy..ey {
                    s.dirs.extend_from_slice(&tile.dirs[y * w + sx..y * w + ex]);
                }
                Frustum::from_rays(tile.origin, &s.dirs)
            } else {
                None
            };
            s.cands.clear();
            for (c, cf) in frames.iter().enumerate() {
                let culled = match (&beam, &fr) {
                    (Some(b), _) => b.culls(&cf.world),
                    (None, Some(f)) => f.cull_box(&cf.world),
                    (None, None) => false,
                };
                if !culled && s.origins[c].is_some() {
                    s.cands.push(c as u32);
                }
            }
            sub_tile_entries(trees, frames, tile, bounds, s);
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

/// The sub-tile's clusters and entry points (`s.entries`): for every candidate cluster of the
/// sub-tile (`s.cands`), the rest-space beam of the sub-tile's rays ([`rest_beam`], from the
/// direction bounds `bounds`) culls the cluster or finds the deepest node whose subtree holds
/// every leaf a ray of the sub-tile can reach ([`entry_point`]); without a beam (mixed
/// rest-space signs, an invalid direction) the packets start at the root.
fn sub_tile_entries(
    trees: &[KdTree],
    frames: &[ClusterFrame],
    tile: &TileRays,
    bounds: Option<(Vec3A, Vec3A)>,
    s: &mut SpaceTimeScratch,
) {
    s.entries.clear();
    for k in 0..s.cands.len() {
        let c = s.cands[k];
        let (tree, lo_c) = (&trees[c as usize], s.origins[c as usize]);
        let Some(lo_c) = lo_c else {
            continue;
        };
        let beam = bounds
            .and_then(|(lo, hi)| rest_beam(&frames[c as usize].inv, lo, hi, lo_c.o, tile.t_max));
        let entry = match beam {
            Some(b) => {
                let (e, _visited) = entry_point(tree, &b, lo_c.delta);
                crate::count!(s, steps += _visited);
                match e {
                    Some(e) => e,
                    None => {
                        crate::count!(s, culled += 1);
                        continue;
                    }
                }
            }
            None => (0, lo_c.root),
        };
        s.entries.push(SubTileEntry {
            cluster: c,
            node: entry.0,
            fat_voxel: entry.1,
        });
    }
}

/// Componentwise bounds `(lo, hi)` of the directions of the rectangle `[x0, x1) × [y0, y1)` of
/// `tile`; `None` when a direction is not finite or zero (or `t_max` is NaN).
fn dir_bounds(
    tile: &TileRays,
    (x0, y0, x1, y1): (usize, usize, usize, usize),
) -> Option<(Vec3A, Vec3A)> {
    let w = tile.width as usize;
    let mut lo = Vec3A::INFINITY;
    let mut hi = Vec3A::NEG_INFINITY;
    let mut ok = !tile.t_max.is_nan();
    for y in y0..y1 {
        for &d in &tile.dirs[y * w + x0..y * w + x1] {
            ok &= d.is_finite() && d != Vec3A::ZERO;
            lo = lo.min(d);
            hi = hi.max(d);
        }
    }
    ok.then_some((lo, hi))
}

/// The world-space beam of rays from `origin` with directions in the box `[lo, hi]`; `None`
/// unless every axis has one strict sign. `1/d` is decreasing on each half-line and rounding is
/// monotonic, so every lane's `fl(1/d)` lies in `[fl(1/hi), fl(1/lo)]` (as
/// [`Beam`]'s `of_block` in the kd-tree).
fn world_beam(lo: Vec3A, hi: Vec3A, origin: Vec3A, t_max: f32) -> Option<Beam> {
    if !origin.is_finite() {
        return None;
    }
    let mut negative = [false; 3];
    for k in 0..3 {
        if hi[k] < 0.0 {
            negative[k] = true;
        } else if lo[k] <= 0.0 {
            return None;
        }
    }
    Some(Beam {
        origin,
        inv_min: Vec3A::ONE / hi,
        inv_max: Vec3A::ONE / lo,
        negative,
        t_max,
        planes: None,
    })
}

/// The beam, in a cluster's rest space, of rays from the tile origin whose world directions lie
/// in the box `[lo, hi]`; `o` is the origin in rest space ([`LocalOrigin::o`]). `None` when the
/// rest-space directions can change sign on some axis (or are too small to bound safely).
///
/// **Conservative.** A lane's rest-space direction is `fl32(fl64(L⁻¹·d))`
/// ([`LocalOrigin::local_dir`]). Component `i` of the exact `L⁻¹·d` lies in the interval sum
/// `Σ_j m_ij·[lo_j, hi_j]` (d in the box); evaluating it in f64 and the lane's f64 product both
/// err by less than `1e-12·Σ_j |m_ij|·max(|lo_j|, |hi_j|)` (a few f64 ulps of the terms), so the
/// padded f64 interval holds the lane's f64 value. Rounding to f32 is monotonic: moving the
/// ends outward by `2⁻²²` of their size before rounding (a rounding moves a normal number by at
/// most `2⁻²⁴` of it) gives f32 ends `[a, b]` with `a ≤ d'_i ≤ b`. With `a, b` of one strict sign,
/// `1/d'` (rounded, monotonic) lies in `[fl(1/b), fl(1/a)]`: the interval [`Beam`] needs, so
/// [`Beam::culls`] never culls a box one of these rays meets.
fn rest_beam(inv: &Affine64, lo: Vec3A, hi: Vec3A, o: Vec3A, t_max: f32) -> Option<Beam> {
    let m = inv.m.transpose(); // rows of L⁻¹
    let (lo, hi) = (lo.as_dvec3(), hi.as_dvec3());
    let mut inv_min = Vec3A::ZERO;
    let mut inv_max = Vec3A::ZERO;
    let mut negative = [false; 3];
    for (i, row) in [m.x_axis, m.y_axis, m.z_axis].iter().enumerate() {
        let (mut a, mut b, mut mag) = (0.0f64, 0.0f64, 0.0f64);
        for j in 0..3 {
            let (p, q) = (row[j] * lo[j], row[j] * hi[j]);
            a += p.min(q);
            b += p.max(q);
            mag += p.abs().max(q.abs());
        }
        let pad = 1e-12 * mag;
        let (a, b) = (a - pad, b + pad);
        const TINY: f64 = 1e-30;
        const OUT: f64 = 1.0 / 4_194_304.0; // 2⁻²²
        let (a32, b32) = if a >= TINY {
            ((a * (1.0 - OUT)) as f32, (b * (1.0 + OUT)) as f32)
        } else if b <= -TINY {
            negative[i] = true;
            ((a * (1.0 + OUT)) as f32, (b * (1.0 - OUT)) as f32)
        } else {
            return None;
        };
        if !(a32.is_finite() && b32.is_finite()) || a32 == 0.0 || b32 == 0.0 {
            return None;
        }
        (inv_min[i], inv_max[i]) = (1.0 / b32, 1.0 / a32);
    }
    Some(Beam {
        origin: o,
        inv_min,
        inv_max,
        negative,
        t_max,
        planes: None,
    })
}

/// `b` grown by `d` on every side.
#[inline]
fn grow(b: &Aabb, d: f32) -> Aabb {
    Aabb::new(b.min - d, b.max + d)
}

/// Entry-point search in a cluster's tree (Reshetov et al. 2005, as [`Beam`]'s kd-tree use):
/// from the root, descend while exactly one child's voxel grown by the fat-ray radius `delta`
/// survives [`Beam::culls`] (an empty leaf counts as culled). Returns the node and its grown
/// voxel (`None`: no ray of the beam comes within `δ` of a non-empty leaf) and the nodes
/// examined.
///
/// The fat-ray traversal enters exactly the nodes whose voxel the ray passes within `δ` of
/// ([`super::traverse`]), and a hit point lies in a leaf voxel holding its triangle: culling the
/// `δ`-grown voxels drops no leaf a ray of the beam can hit in, so the returned node's subtree
/// holds all of them, and each lane starts there with its slab interval in the grown voxel (the
/// same arithmetic as the grown root box it would otherwise start from).
fn entry_point(tree: &KdTree, beam: &Beam, delta: f32) -> (Option<(u32, Aabb)>, usize) {
    let culled = |node: u32, v: &Aabb| {
        let n = tree.nodes[node as usize];
        (n.is_leaf() && n.count() == 0) || beam.culls(&grow(v, delta))
    };
    if tree.nodes.is_empty() || culled(0, &tree.bounds) {
        return (None, 1);
    }
    let (mut node, mut voxel, mut visited) = (0u32, tree.bounds, 1);
    loop {
        let n = tree.nodes[node as usize];
        if n.is_leaf() {
            break;
        }
        let (vl, vr) = split_voxel(&voxel, n.axis(), n.split());
        let c = n.child();
        visited += 2;
        (node, voxel) = match (!culled(c, &vl), !culled(c + 1, &vr)) {
            (true, true) => break,
            (true, false) => (c, vl),
            (false, true) => (c + 1, vr),
            (false, false) => return (None, visited),
        };
    }
    (Some((node, grow(&voxel, delta))), visited)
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
    for (slot, e) in s.entries.iter().enumerate() {
        let c = e.cluster;
        let (hit, entry, _) =
            slab4_common(&frames[c as usize].world, tile.origin, &inv, t_min, t_max);
        let hit = hit & vmask;
        if hit.any() {
            s.order4.push(PacketEntry {
                t: F32x4::select(hit, entry, inf).hmin(),
                cluster: c,
                slot: slot as u32,
                entry,
                hit,
            });
        }
    }
    crate::count!(s, steps += s.entries.len() * nvalid);
    sort_entries(&mut s.order4);
    for k in 0..s.order4.len() {
        let PacketEntry {
            cluster,
            slot,
            entry,
            hit,
            ..
        } = s.order4[k];
        let start = s.entries[slot as usize];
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
        let (rhit, tn, tf) = slab4_common(&start.fat_voxel, lo.o, &linv, t_min, bt);
        let live = rhit & M32x4::from_array(alive);
        if live.none() {
            continue;
        }
        let lead = local[live.bitmask().trailing_zeros() as usize];
        let lanes = Lanes { d, inv: linv, lead };
        traverse_cluster4(
            &trees[c],
            start.node,
            &lo,
            &lanes,
            (F32x4::select(live, tn, inf), F32x4::select(live, tf, -inf)),
            (frame, tile.origin, &dirs),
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
    start: u32,
    lo: &LocalOrigin,
    lanes: &Lanes,
    root: (F32x4, F32x4),
    (frame, origin, dirs): (&Frame, Vec3A, &[Vec3A; 4]),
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
    let mut cur = Some((start, root.0, root.1));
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
            let m = keep_lanes(frame, tri, [v0, v1, v2], hit.bitmask(), |l| {
                (origin, dirs[l])
            });
            let (t, u, v) = (t.to_array(), u.to_array(), v.to_array());
            for l in 0..4 {
                if m >> l & 1 == 0 {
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

    fn rand_map(r: &mut impl FnMut() -> f32, i: usize) -> Affine64 {
        use glam::{DMat3, DVec3};
        let mut v = || DVec3::new(r() as f64, r() as f64, r() as f64);
        let m = match i % 4 {
            0 => DMat3::IDENTITY,
            1 => DMat3::from_cols(v(), v(), v()),
            2 => {
                DMat3::from_diagonal(DVec3::new(-1.0, 2.0, 0.5)) * DMat3::from_rotation_y(i as f64)
            }
            _ => DMat3::from_rotation_z(0.3 * i as f64) * DMat3::from_rotation_x(1.7),
        };
        Affine64 { m, b: v() }
    }

    /// Every lane's rest-space direction `fl32(L⁻¹·d)` and its `1/d'` lie in the beam of the
    /// direction box (strict signs), for rotations, flips, shears and random maps.
    #[test]
    fn rest_beam_bounds_every_lane() {
        let mut rng = crate::scene::procedural::Rng::new(21);
        let mut r = || rng.range(-1.0, 1.0);
        let mut some = 0;
        for i in 0..3000 {
            let inv = rand_map(&mut r, i);
            let c = Vec3A::new(r(), r(), r());
            let e = Vec3A::new(r(), r(), r()).abs() * [0.3, 0.01, 1e-4][i % 3];
            let (lo, hi) = (c - e, c + e);
            let Some(beam) = rest_beam(&inv, lo, hi, Vec3A::ZERO, 1.0) else {
                continue;
            };
            some += 1;
            for k in 0..40 {
                let f = Vec3A::new(r(), r(), r()) * 0.5 + 0.5;
                let mut d = lo + (hi - lo) * f;
                if k < 8 {
                    d = Vec3A::select(
                        glam::BVec3A::new(k & 1 != 0, k & 2 != 0, k & 4 != 0),
                        hi,
                        lo,
                    );
                }
                let dl = inv.apply_dir(d.as_dvec3()).as_vec3a();
                let il = Vec3A::ONE / dl;
                for a in 0..3 {
                    assert_eq!(il[a].is_sign_negative(), beam.negative[a], "{inv:?} {d}");
                    assert!(
                        beam.inv_min[a] <= il[a] && il[a] <= beam.inv_max[a],
                        "axis {a}: {} not in [{}, {}]",
                        il[a],
                        beam.inv_min[a],
                        beam.inv_max[a]
                    );
                }
            }
        }
        assert!(some > 1000, "only {some} beams");
    }

    /// The entry node's subtree holds every non-empty leaf whose `δ`-grown voxel a ray of the
    /// beam meets (none when the search culls the tree).
    #[test]
    fn entry_point_holds_every_reachable_leaf() {
        let mut rng = crate::scene::procedural::Rng::new(8);
        let boxes = super::super::build::random_boxes(&mut rng, 1500, 0.2);
        let mut r = || rng.range(0.0, 1.0);
        let items: Vec<u32> = (0..boxes.len() as u32).collect();
        let tree = KdTree::build(&boxes, &items).unwrap();
        // Leaves with their voxels and ancestors.
        let mut leaves = Vec::new();
        let mut stack = vec![(0u32, tree.bounds, vec![0u32])];
        while let Some((n, v, path)) = stack.pop() {
            let node = tree.nodes[n as usize];
            if node.is_leaf() {
                if node.count() > 0 {
                    leaves.push((v, path));
                }
                continue;
            }
            let (vl, vr) = split_voxel(&v, node.axis(), node.split());
            for (c, vc) in [(node.child(), vl), (node.child() + 1, vr)] {
                let mut p = path.clone();
                p.push(c);
                stack.push((c, vc, p));
            }
        }
        let (mut deep, mut culled) = (0, 0);
        for i in 0..400 {
            let o = Vec3A::new(r(), r(), r()) * 16.0 - 3.0;
            let spread = if i % 4 == 3 { 60.0 } else { 10.0 };
            let target = Vec3A::new(r(), r(), r()) * spread - (spread - 10.0) * 0.5;
            let c = target - o;
            let e = c.abs() * [0.002, 0.02, 0.1][i % 3];
            let (lo, hi) = (c - e, c + e);
            let delta = [0.0, 0.02, 0.4][i % 3];
            let Some(beam) = world_beam(lo, hi, o, f32::INFINITY) else {
                continue;
            };
            let (entry, _) = entry_point(&tree, &beam, delta);
            match entry {
                Some((n, _)) => deep += (n != 0) as usize,
                None => culled += 1,
            }
            for k in 0..30 {
                let f = Vec3A::new(r(), r(), r());
                let d = lo + (hi - lo) * if k == 0 { Vec3A::ZERO } else { f };
                let ray = Ray::new(o, d);
                for (v, path) in &leaves {
                    if grow(v, delta).intersect_ray(&ray).is_some() {
                        let (n, _) = entry.expect("a reachable leaf in a culled tree");
                        assert!(path.contains(&n), "leaf outside the entry's subtree");
                    }
                }
            }
        }
        assert!(deep > 50 && culled > 20, "deep {deep}, culled {culled}");
    }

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
