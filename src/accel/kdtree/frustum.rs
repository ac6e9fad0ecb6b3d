//! Frustum traversal of a tile of rays with a common origin: inverse frustum culling of kd-tree
//! cells and adaptive frustum splitting in the spirit of MLRTA (Reshetov, Soupikov, Hurley,
//! "Multi-level ray tracing algorithm", SIGGRAPH 2005; docs/algorithms.md §3.3–§3.6).
//!
//! A beam of rays `o + t·d_r` with a common origin and equal direction signs is bounded per axis
//! by the interval `[min_r 1/d_r,k, max_r 1/d_r,k]`. A cell `B` is culled (no ray of the beam
//! can meet it) when
//!
//! `max_k min_r (near_k − o_k)/d_r,k  >  min_k max_r (far_k − o_k)/d_r,k`
//!
//! (clipped to `[0, t_max]`): for every ray `t_enter(r) >= lhs > rhs >= t_exit(r)`. The
//! extrema over the rays are products of one coordinate difference with an end of the interval
//! (rounding is monotonic, so they bound every ray's f32 slab values), compared with a small
//! relative margin. The entry-point search descends from the beam's parent entry while exactly
//! one child survives culling (an empty leaf counts as culled); the deepest such node contains
//! every leaf the beam can reach. A tile's beams are computed once per 4×4 block and merged per
//! region; regions are split 2×2 and searched again down to 16×16 rays (or until the entry is a
//! leaf), then each 4×4 block is traced as one 16-ray wide packet from the entry node
//! (`packet.rs`), each ray starting with its slab interval in the entry voxel. Blocks whose
//! directions do not share signs get no beam (no culling); their packets are traced once per
//! direction octant.

use super::node::{split_voxel, KdTree};
use super::packet::{octant_masks, PacketHits, PacketStack};
use super::traverse::STACK;
use crate::accel::{Counters, TileRays};
use crate::math::{Aabb, Hit};
use crate::scene::Frame;
use crate::simd::{slab_n, F32x4, Frustum, RayN, RayPreN};
use glam::Vec3A;

/// Makes the beam of a block `(x0, y0, w, h)` of a tile ([`Beam::of_block`], [`Beam::of_corners`]).
type BeamOf = fn(&TileRays, (u32, u32, u32, u32)) -> Option<Beam>;

/// Relative margin of the cull comparison (rounding of the coordinate differences).
const CULL_PAD: f32 = 1e-6;

/// Interval bounds of a beam of rays with a common origin and equal direction signs.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Beam {
    pub origin: Vec3A,
    pub inv_min: Vec3A,
    pub inv_max: Vec3A,
    /// Sign bit of every ray's `1/d` per axis.
    pub negative: [bool; 3],
    pub t_max: f32,
    /// Optional side planes of the same rays (the SIMD core's [`Frustum`], p-vertex test),
    /// tested in addition to the intervals when set (`None` from `Beam::of_block`).
    pub planes: Option<Frustum>,
}

impl Beam {
    /// The beam of `dirs` from `origin`; `None` when a direction is invalid or the directions'
    /// signs (of `1/d`, so `−0` counts as negative) differ on some axis.
    fn new(origin: Vec3A, dirs: impl IntoIterator<Item = Vec3A>, t_max: f32) -> Option<Beam> {
        if !origin.is_finite() || t_max.is_nan() {
            return None;
        }
        let mut it = dirs.into_iter();
        let d0 = it.next()?;
        let valid = |d: Vec3A| d.is_finite() && d != Vec3A::ZERO;
        if !valid(d0) {
            return None;
        }
        let i0 = Vec3A::ONE / d0;
        let negative = [
            i0.x.is_sign_negative(),
            i0.y.is_sign_negative(),
            i0.z.is_sign_negative(),
        ];
        let (mut lo, mut hi) = (i0, i0);
        for d in it {
            if !valid(d) {
                return None;
            }
            let inv = Vec3A::ONE / d;
            for k in 0..3 {
                if inv[k].is_sign_negative() != negative[k] {
                    return None;
                }
            }
            lo = lo.min(inv);
            hi = hi.max(inv);
        }
        Some(Beam {
            origin,
            inv_min: lo,
            inv_max: hi,
            negative,
            t_max,
            planes: None,
        })
    }

    /// The beam of the rays of the rectangle `(x0, y0, w, h)` of `tile`; `None` when a
    /// direction is invalid or the directions' signs (of `1/d`, so `−0` counts as negative)
    /// differ on some axis. No division per ray: `1/d` is
    /// decreasing on each sign's half-line and rounding is monotonic, so over rays of one sign
    /// `min_r fl(1/d_r) = fl(1/max_r d_r)` and `max_r fl(1/d_r) = fl(1/min_r d_r)` (zeros give
    /// the same infinities as [`Ray::inv_dir`](crate::math::Ray::inv_dir)).
    fn of_block(tile: &TileRays, (x0, y0, w, h): (u32, u32, u32, u32)) -> Option<Beam> {
        if !tile.origin.is_finite() || tile.t_max.is_nan() || w == 0 || h == 0 {
            return None;
        }
        let mut lo = Vec3A::INFINITY;
        let mut hi = Vec3A::NEG_INFINITY;
        let (mut all_neg, mut any_neg) = (7u32, 0u32);
        for y in y0..y0 + h {
            let row = (y * tile.width) as usize;
            for &d in &tile.dirs[row + x0 as usize..row + (x0 + w) as usize] {
                if !d.is_finite() || d == Vec3A::ZERO {
                    return None;
                }
                lo = lo.min(d);
                hi = hi.max(d);
                let m = d.is_negative_bitmask();
                all_neg &= m;
                any_neg |= m;
            }
        }
        if all_neg != any_neg {
            return None;
        }
        Some(Beam {
            origin: tile.origin,
            inv_min: Vec3A::ONE / hi,
            inv_max: Vec3A::ONE / lo,
            negative: [0, 1, 2].map(|k| any_neg >> k & 1 != 0),
            t_max: tile.t_max,
            planes: None,
        })
    }

    /// The beam of the four corner rays of the rectangle `(x0, y0, w, h)` of `tile` only (the
    /// inexact knob of [`KdTree::trace_tile_frustum_corners`]).
    fn of_corners(tile: &TileRays, (x0, y0, w, h): (u32, u32, u32, u32)) -> Option<Beam> {
        if w == 0 || h == 0 {
            return None;
        }
        let at = |x: u32, y: u32| tile.dirs[(y * tile.width + x) as usize];
        let (x1, y1) = (x0 + w - 1, y0 + h - 1);
        let corners = [at(x0, y0), at(x1, y0), at(x0, y1), at(x1, y1)];
        Beam::new(tile.origin, corners, tile.t_max)
    }

    /// The beam of the rays of both beams (`None` when their direction signs differ).
    pub(crate) fn merge(&self, o: &Beam) -> Option<Beam> {
        (self.negative == o.negative && self.origin == o.origin).then(|| Beam {
            inv_min: self.inv_min.min(o.inv_min),
            inv_max: self.inv_max.max(o.inv_max),
            t_max: self.t_max.max(o.t_max),
            planes: None,
            ..*self
        })
    }

    /// True when no ray of the beam can meet the closed box `b` within `[0, t_max]`.
    #[inline]
    pub(crate) fn culls(&self, b: &Aabb) -> bool {
        let mut enter = 0.0f32;
        let mut exit = self.t_max;
        for k in 0..3 {
            let lo = b.min[k] - self.origin[k];
            let hi = b.max[k] - self.origin[k];
            let (xn, xf) = if self.negative[k] { (hi, lo) } else { (lo, hi) };
            let (imin, imax) = (self.inv_min[k], self.inv_max[k]);
            let tn = if xn >= 0.0 { xn * imin } else { xn * imax };
            let tf = if xf >= 0.0 { xf * imax } else { xf * imin };
            // NaN (0·inf: origin in a face plane, a ray parallel to it) is ignored by max/min,
            // which only loosens the test.
            enter = enter.max(tn);
            exit = exit.min(tf);
        }
        enter > exit + (enter.abs() + exit.abs()) * CULL_PAD
            || self.planes.as_ref().is_some_and(|f| f.cull_box(b))
    }
}

/// An entry point: node, its voxel and depth.
#[derive(Clone, Copy, Debug)]
struct Entry {
    node: u32,
    voxel: Aabb,
    depth: u32,
}

impl KdTree {
    fn culled(&self, beam: &Beam, node: u32, voxel: &Aabb) -> bool {
        let n = self.nodes[node as usize];
        (n.is_leaf() && n.count() == 0) || beam.culls(voxel)
    }

    /// Entry-point search: descends from `e` while exactly one child survives culling. `None`
    /// when no cell of the subtree can be reached by the beam.
    fn entry_point(&self, beam: &Beam, mut e: Entry) -> Option<Entry> {
        if self.culled(beam, e.node, &e.voxel) {
            return None;
        }
        loop {
            let n = self.nodes[e.node as usize];
            if n.is_leaf() {
                return Some(e);
            }
            let (vl, vr) = split_voxel(&e.voxel, n.axis(), n.split());
            let c = n.child();
            let keep_l = !self.culled(beam, c, &vl);
            let keep_r = !self.culled(beam, c + 1, &vr);
            e = match (keep_l, keep_r) {
                (true, true) => return Some(e),
                (true, false) => Entry {
                    node: c,
                    voxel: vl,
                    depth: e.depth + 1,
                },
                (false, true) => Entry {
                    node: c + 1,
                    voxel: vr,
                    depth: e.depth + 1,
                },
                (false, false) => return None,
            };
        }
    }

    /// Closest hits of a tile of rays with a common origin (frustum traversal with adaptive
    /// splitting); `out[i]` is the hit of `tile.dirs[i]`.
    pub fn trace_tile_frustum(
        &self,
        frame: &Frame,
        tile: &TileRays,
        out: &mut [Option<Hit>],
        s: &mut Counters,
    ) {
        self.trace_tile_beams(frame, tile, out, s, Beam::of_block);
    }

    /// The inexact knob `kdtree-frustum-corners`: [`KdTree::trace_tile_frustum`] with each 4×4
    /// block's beam bounded by its four corner rays only ([`Beam::of_corners`]). Exact when the
    /// block's directions are affine in the pixel coordinates (camera rays: the extremes of each
    /// component are at the corners); a tile of scattered directions (shadow rays towards a point
    /// light, jittered rays) can have rays outside the beam, which then miss what the culling cut.
    pub(crate) fn trace_tile_frustum_corners(
        &self,
        frame: &Frame,
        tile: &TileRays,
        out: &mut [Option<Hit>],
        s: &mut Counters,
    ) {
        self.trace_tile_beams(frame, tile, out, s, Beam::of_corners);
    }

    /// [`KdTree::trace_tile_frustum`] with the per-block beams made by `beam_of` (called once
    /// per 4×4 block, outside the per-ray loops).
    fn trace_tile_beams(
        &self,
        frame: &Frame,
        tile: &TileRays,
        out: &mut [Option<Hit>],
        s: &mut Counters,
        beam_of: BeamOf,
    ) {
        let n = tile.dirs.len().min(out.len());
        out[..n].fill(None);
        if self.nodes.is_empty() || n == 0 || tile.width == 0 {
            return;
        }
        let w = tile.width;
        let h = (n / w as usize) as u32;
        let root = Entry {
            node: 0,
            voxel: self.bounds,
            depth: 0,
        };
        let full = (w * h) as usize;
        if tile.origin.is_finite() && !tile.t_max.is_nan() && h > 0 {
            // One beam per 4×4 block (a region's beam is the merge of its blocks' beams).
            let (bw, bh) = (w.div_ceil(BLOCK), h.div_ceil(BLOCK));
            let mut beams = Vec::with_capacity((bw * bh) as usize);
            for by in 0..bh {
                for bx in 0..bw {
                    let (x0, y0) = (bx * BLOCK, by * BLOCK);
                    let rect = (x0, y0, BLOCK.min(w - x0), BLOCK.min(h - y0));
                    beams.push(beam_of(tile, rect));
                }
            }
            let grid = BlockGrid {
                tile,
                beams: &beams,
                bw,
                w,
                h,
            };
            let mut stack = PacketStack::with_capacity(STACK);
            self.region(frame, &grid, (0, 0, bw, bh), root, out, &mut stack, s);
        }
        // Rays of an incomplete last row (or a bad origin, which gives misses).
        let skip = if tile.origin.is_finite() { full } else { 0 };
        for (i, o) in out.iter_mut().enumerate().take(n).skip(skip) {
            *o = self.intersect(frame, &tile.ray(i), s);
        }
    }

    /// A region of `bw × bh` blocks from block `(bx0, by0)`: entry-point search with the
    /// region's beam, then 2×2 splitting or tracing.
    #[allow(clippy::too_many_arguments)]
    fn region(
        &self,
        frame: &Frame,
        g: &BlockGrid<'_>,
        (bx0, by0, bw, bh): (u32, u32, u32, u32),
        entry: Entry,
        out: &mut [Option<Hit>],
        stack: &mut PacketStack<PACKET>,
        s: &mut Counters,
    ) {
        let mut beam = g.beams[(by0 * g.bw + bx0) as usize];
        for by in by0..by0 + bh {
            for bx in bx0..bx0 + bw {
                let b = g.beams[(by * g.bw + bx) as usize];
                beam = beam.zip(b).and_then(|(a, b)| a.merge(&b));
            }
        }
        let small = bw * bh <= MIN_BLOCKS;
        let entry = match beam {
            Some(b) => match self.entry_point(&b, entry) {
                Some(e) => e,
                // No ray of the region reaches any non-empty cell: all miss (`out` is cleared).
                None => {
                    crate::count!(s, rays += g.rays_in(bx0, by0, bw, bh));
                    return;
                }
            },
            None => {
                crate::count!(s, fallbacks += small as u32);
                entry
            }
        };
        if small || self.nodes[entry.node as usize].is_leaf() {
            for by in by0..by0 + bh {
                for bx in bx0..bx0 + bw {
                    let (x0, y0) = (bx * BLOCK, by * BLOCK);
                    let rect = (x0, y0, BLOCK.min(g.w - x0), BLOCK.min(g.h - y0));
                    self.trace_block(
                        frame,
                        g.tile,
                        rect,
                        (entry.node, &entry.voxel),
                        out,
                        stack,
                        s,
                    );
                    crate::count!(s, entry_depth += entry.depth * rect.2 * rect.3);
                }
            }
            return;
        }
        let (wl, hl) = (bw.div_ceil(2), bh.div_ceil(2));
        for (qx, qw) in [(bx0, wl), (bx0 + wl, bw - wl)] {
            for (qy, qh) in [(by0, hl), (by0 + hl, bh - hl)] {
                if qw > 0 && qh > 0 {
                    self.region(frame, g, (qx, qy, qw, qh), entry, out, stack, s);
                }
            }
        }
    }

    /// Traces the rays of the rectangle `(x0, y0, w, h)` (at most 16 rays) of `tile` as one
    /// wide packet from node `start` with voxel `voxel` (lanes split by direction octant).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn trace_block(
        &self,
        frame: &Frame,
        tile: &TileRays,
        (x0, y0, w, h): (u32, u32, u32, u32),
        (start, voxel): (u32, &Aabb),
        out: &mut [Option<Hit>],
        stack: &mut PacketStack<PACKET>,
        s: &mut Counters,
    ) {
        let (rn, idx, k) = block_rays(tile, (x0, y0, w, h));
        crate::count!(s, rays += k);
        let slab = slab_n(&rn, voxel, &rn.t_max);
        let active = rn.active & slab.hit;
        if active == 0 {
            return;
        }
        let pre = RayPreN::new(&rn);
        let mut best = PacketHits::new(&rn);
        let (masks, octs, groups) = octant_masks(&rn, active);
        crate::count!(s, fallbacks += (groups > 1) as u32);
        for g in 0..groups {
            self.packet_n(
                frame,
                &rn,
                &pre,
                start,
                slab.t_near,
                slab.t_far,
                masks[g],
                octs[g],
                &mut best,
                stack,
                s,
            );
        }
        for (i, &o) in idx.iter().enumerate().take(k) {
            out[o] = best.hit(frame, i);
        }
    }
}

/// The rays of the rectangle `(x0, y0, w, h)` (at most [`PACKET`] rays, row-major) of `tile`
/// as a wide packet, their indices in the tile and their number `k`. Lanes from `k` on repeat
/// lane 0's direction but are inactive (`t_max = -1`), so per-lane extrema over all lanes are
/// those of the `k` rays. Equal lane by lane to `RayN::from_rays` of `tile.ray(i)`.
pub(crate) fn block_rays(
    tile: &TileRays,
    (x0, y0, w, h): (u32, u32, u32, u32),
) -> (RayN<PACKET>, [usize; PACKET], usize) {
    let tw = tile.width as usize;
    let mut idx = [0usize; PACKET];
    // No lane active, `t_max = -1` everywhere.
    let mut rn = RayN::<PACKET>::from_rays(&[]);
    let mut k = 0;
    for y in y0 as usize..(y0 + h) as usize {
        for x in x0 as usize..(x0 + w) as usize {
            if k < PACKET {
                idx[k] = y * tw + x;
                k += 1;
            }
        }
    }
    let valid_o = tile.origin.is_finite() && !tile.t_max.is_nan();
    for i in 0..PACKET {
        let d = tile.dirs[idx[if i < k { i } else { 0 }]];
        for a in 0..3 {
            rn.o[a][i] = tile.origin[a];
            rn.d[a][i] = d[a];
        }
        if i < k {
            rn.t_max[i] = tile.t_max;
            rn.active |= ((valid_o && d.is_finite() && d != Vec3A::ZERO) as u32) << i;
        }
    }
    let one = F32x4::splat(1.0);
    for a in 0..3 {
        for c in 0..PACKET / 4 {
            let d = F32x4::new(
                rn.d[a][4 * c],
                rn.d[a][4 * c + 1],
                rn.d[a][4 * c + 2],
                rn.d[a][4 * c + 3],
            );
            rn.inv_d[a][4 * c..4 * c + 4].copy_from_slice(&(one / d).to_array());
        }
    }
    (rn, idx, k)
}

/// Rays per wide packet (a 4×4 block).
const PACKET: usize = 16;
/// Edge of a block in rays.
const BLOCK: u32 = 4;
/// Regions of at most this many blocks (16×16 rays) are traced without further splitting.
/// Measured (wave 100K 512², 1 thread, callgrind, trace instructions): 1 block 635M, 4 blocks
/// 625M, 16 blocks 620M; the 16-ray packets already share the upper levels, so deeper entry
/// points save little.
const MIN_BLOCKS: u32 = 16;

/// The blocks of a tile and their beams (`None`: mixed signs or an invalid direction).
struct BlockGrid<'a> {
    tile: &'a TileRays<'a>,
    beams: &'a [Option<Beam>],
    bw: u32,
    w: u32,
    h: u32,
}

impl BlockGrid<'_> {
    /// Rays in a region of blocks (the `stats` ray count of a culled region).
    #[cfg_attr(not(feature = "stats"), allow(dead_code))]
    fn rays_in(&self, bx0: u32, by0: u32, bw: u32, bh: u32) -> u32 {
        let xs = ((bx0 + bw) * BLOCK).min(self.w) - bx0 * BLOCK;
        let ys = ((by0 + bh) * BLOCK).min(self.h) - by0 * BLOCK;
        xs * ys
    }
}
