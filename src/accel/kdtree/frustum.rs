//! Frustum traversal of a tile of rays with a common origin: inverse frustum culling of kd-tree
//! cells and adaptive frustum splitting in the spirit of MLRTA (Reshetov, Soupikov, Hurley,
//! "Multi-level ray tracing algorithm", SIGGRAPH 2005; algorithms.md §3.3–§3.6).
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
//! every leaf the beam can reach. Tiles are split 2×2 and searched again until 8×8 rays, or until
//! the entry is a leaf, then traced as 2×2 packets from the entry node, each ray starting with
//! its slab interval in the entry voxel. Regions whose directions do not share signs are split
//! further; at the smallest size their packets are split by octant.

use super::node::{split_voxel, KdTree};
use super::traverse::{lane_octant, octant_groups};
use crate::accel::{Counters, TileRays};
use crate::math::{Aabb, Hit, Ray};
use crate::scene::Frame;
use crate::simd::{Frustum, Ray4};
use glam::Vec3A;

/// Relative margin of the cull comparison (rounding of the coordinate differences).
const CULL_PAD: f32 = 1e-6;

/// Rays in a region at or below which the beam is no longer split.
const MIN_RAYS: u32 = 64;

/// Interval bounds of a beam of rays with a common origin and equal direction signs.
#[derive(Clone, Copy, Debug)]
pub struct Beam {
    pub origin: Vec3A,
    pub inv_min: Vec3A,
    pub inv_max: Vec3A,
    /// Sign bit of every ray's `1/d` per axis.
    pub negative: [bool; 3],
    pub t_max: f32,
    /// Optional side planes of the same rays (the SIMD core's [`Frustum`], p-vertex test),
    /// tested in addition to the intervals when set (`None` from [`Beam::new`]).
    pub planes: Option<Frustum>,
}

impl Beam {
    /// The beam of `dirs` from `origin`; `None` when a direction is invalid or the directions'
    /// signs (of `1/d`, so `−0` counts as negative) differ on some axis.
    pub fn new(origin: Vec3A, dirs: impl IntoIterator<Item = Vec3A>, t_max: f32) -> Option<Beam> {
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

    /// True when no ray of the beam can meet the closed box `b` within `[0, t_max]`.
    #[inline]
    pub fn culls(&self, b: &Aabb) -> bool {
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
        if tile.origin.is_finite() && !tile.t_max.is_nan() && h > 0 {
            let mut buf = Vec::with_capacity((w * h) as usize);
            self.region(frame, tile, (0, 0, w, h), root, out, &mut buf, s);
        }
        // Rays of an incomplete last row (or a bad origin, which gives misses).
        for (i, o) in out
            .iter_mut()
            .enumerate()
            .take(n)
            .skip((w * h) as usize * tile.origin.is_finite() as usize)
        {
            *o = self.intersect(frame, &tile.ray(i), s);
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn region(
        &self,
        frame: &Frame,
        tile: &TileRays,
        (x0, y0, w, h): (u32, u32, u32, u32),
        entry: Entry,
        out: &mut [Option<Hit>],
        buf: &mut Vec<Vec3A>,
        s: &mut Counters,
    ) {
        let tw = tile.width;
        buf.clear();
        buf.extend(
            (y0..y0 + h).flat_map(|y| (x0..x0 + w).map(move |x| tile.dirs[(y * tw + x) as usize])),
        );
        // Tried: also culling with the SIMD core's plane frustum (`b.planes =
        // Frustum::from_rays(..)`): the same entry depths (2.53 per ray on wave 100K at 1024²),
        // slower, so the interval test alone is used.
        let beam = Beam::new(tile.origin, buf.iter().copied(), tile.t_max);
        let small = w * h <= MIN_RAYS;
        let entry = match beam {
            Some(b) => match self.entry_point(&b, entry) {
                Some(e) => e,
                // No ray of the region reaches any non-empty cell: all miss (`out` is cleared).
                None => {
                    crate::count!(s, rays += w * h);
                    return;
                }
            },
            None if small => {
                crate::count!(s, fallbacks += 1);
                entry
            }
            None => entry,
        };
        if small || self.nodes[entry.node as usize].is_leaf() || (w < 2 && h < 2) {
            self.packets(frame, tile, (x0, y0, w, h), entry, out, s);
            return;
        }
        let (wl, hl) = (w.div_ceil(2), h.div_ceil(2));
        for (qx, qw) in [(x0, wl), (x0 + wl, w - wl)] {
            for (qy, qh) in [(y0, hl), (y0 + hl, h - hl)] {
                if qw > 0 && qh > 0 {
                    self.region(frame, tile, (qx, qy, qw, qh), entry, out, buf, s);
                }
            }
        }
    }

    /// Traces a region as 2×2 packets from `entry` (lanes grouped by octant).
    fn packets(
        &self,
        frame: &Frame,
        tile: &TileRays,
        (x0, y0, w, h): (u32, u32, u32, u32),
        entry: Entry,
        out: &mut [Option<Hit>],
        s: &mut Counters,
    ) {
        let tw = tile.width;
        let none = Ray::new(tile.origin, Vec3A::ZERO);
        for qy in (y0..y0 + h).step_by(2) {
            for qx in (x0..x0 + w).step_by(2) {
                let mut idx = [usize::MAX; 4];
                let mut rays = [none; 4];
                for (l, (dx, dy)) in [(0, 0), (1, 0), (0, 1), (1, 1)].into_iter().enumerate() {
                    let (x, y) = (qx + dx, qy + dy);
                    if x < x0 + w && y < y0 + h {
                        idx[l] = (y * tw + x) as usize;
                        rays[l] = tile.ray(idx[l]);
                    }
                }
                let r4 = Ray4::from_rays(&rays);
                let mut t0 = [0.0f32; 4];
                let mut t1 = [0.0f32; 4];
                let mut octant = [u8::MAX; 4];
                for l in 0..4 {
                    if !r4.is_active(l) {
                        continue;
                    }
                    crate::count!(s, rays += 1);
                    crate::count!(s, entry_depth += entry.depth);
                    if let Some((a, b)) = entry.voxel.intersect_ray(&rays[l]) {
                        t0[l] = a;
                        t1[l] = b;
                        octant[l] = lane_octant(&r4, l);
                    }
                }
                let mut hits = [None; 4];
                for active in octant_groups(&octant) {
                    self.packet_from(frame, &r4, entry.node, t0, t1, active, &mut hits, s);
                }
                for l in 0..4 {
                    if idx[l] != usize::MAX {
                        out[idx[l]] = hits[l];
                    }
                }
            }
        }
    }
}
