//! Tiles as large coherent packets (Wald, Boulos, Shirley, "Ray Tracing Deformable Scenes Using
//! Dynamic Bounding Volume Hierarchies", ACM TOG 26(1), 2007, §3): a packet of up to
//! `PACKET_EDGE × PACKET_EDGE` rays with a common origin walks the tree once.
//!
//! * **Frustum culling**: at each node the four children are first tested against the packet's
//!   interval bounds ([`PacketFrustum::cull4`], conservative), which also gives each child's
//!   entry bound, the key of the front-to-back order; a popped entry whose bound lies beyond
//!   every ray's closest hit is skipped.
//! * **First-active-ray tracking**: the packet is a list of 4×4-ray chunks (16 lanes, one
//!   AVX-512 register); a surviving child is searched for the first chunk, from the parent's
//!   first active one, that has a ray meeting its box (robust slab test [`slab_n`] with each
//!   lane's closest hit as `t_max`). Chunks before it never see the subtree.
//! * **Misses**: a packet whose frustum misses the root's four children costs only its bounds,
//!   taken in one pass over the tile's directions before any chunk is filled, and one `None`
//!   per ray (every ray's output is written once, no clearing pass); a chunk's watertight
//!   precomputation is made when it reaches its first leaf.
//! * **Leaves**: each chunk from the first active one is slab-tested against the leaf's box, and
//!   only the chunks with a ray inside test the leaf's triangles (watertight kernel
//!   [`intersect_tri_n`], bit for bit the scalar kernel), keeping hits by the tie rule of
//!   [`Hit::closer_than`]. SIMD runs over the packet's rays; divergent rays simply drop out of
//!   chunks (their lanes' intervals miss), so no explicit sub-packets are formed.

use super::build::STACK;
use super::frustum::PacketFrustum;
use super::node::RelBoxes;
use super::Bvh;
use crate::accel::{Counters, TileRays};
use crate::geom::is_degenerate;
use crate::math::{Hit, ENTRY_PAD};
use crate::scene::hit_filter::keep_lanes;
use crate::scene::Frame;
use crate::simd::{CoPre16, CoRays16, F32x4, TriN, CO_LANES as LANES};
use glam::Vec3A;
use std::ops::Range;

/// Edge of a packet in rays. Measured (composite_stage, 1 thread, callgrind, trace Ir): 256²
/// 4: 56.6M, 8: 48.9M, 16: 62.6M; 1024² 8: 460M, 16: 436M.
pub(super) const PACKET_EDGE: u32 = 8;
/// Chunks of a full packet.
pub(super) const MAX_CHUNKS: usize = ((PACKET_EDGE / 4) * (PACKET_EDGE / 4)) as usize;

/// A chunk of a packet (a block of at most 4×4 rays): its rays, the watertight precomputation,
/// the closest hits so far and the lanes' indices in the tile.
#[derive(Clone, Copy, Debug)]
pub(super) struct Chunk {
    pub(super) rays: CoRays16,
    pub(super) pre: LazyPre,
    pub(super) best: Best,
    pub(super) idx: [u32; LANES],
    pub(super) k: usize,
}

/// A chunk's watertight set-up, made on the chunk's first leaf (rays that reach none never need
/// it).
#[derive(Clone, Copy, Debug)]
pub(super) struct LazyPre {
    pub(super) pre: CoPre16,
    pub(super) ready: bool,
}

impl LazyPre {
    /// The set-up of `rays`, made now if it is not yet.
    #[inline]
    pub(super) fn get(&mut self, rays: &CoRays16) -> &CoPre16 {
        if !self.ready {
            self.pre.set(rays);
            self.ready = true;
        }
        &self.pre
    }
}

/// The closest hits of a chunk's lanes so far: `t` starts at the lane's `t_max` (`-inf` in
/// inactive lanes), `tri == u32::MAX`: none.
#[derive(Clone, Copy, Debug)]
pub(super) struct Best {
    pub(super) t: [f32; LANES],
    pub(super) tri: [u32; LANES],
    pub(super) u: [f32; LANES],
    pub(super) v: [f32; LANES],
}

impl Best {
    /// Offers lane `i` the hit of triangle `id` at `h.t[i]`: kept when closer by the tie rule
    /// of [`Hit::closer_than`] (smaller `t`, then smaller triangle id); true when kept. Every
    /// packet traversal accepts its candidate hits here.
    #[inline(always)]
    pub(super) fn offer(&mut self, i: usize, id: u32, h: &TriN<LANES>) -> bool {
        let t = h.t[i];
        let keep = t < self.t[i] || (t == self.t[i] && id < self.tri[i]);
        if keep {
            self.t[i] = t;
            self.tri[i] = id;
            self.u[i] = h.u[i];
            self.v[i] = h.v[i];
        }
        keep
    }

    /// The largest `t` any lane still accepts.
    #[inline]
    pub(super) fn max_t(&self) -> f32 {
        let q = |c: usize| {
            F32x4::from_array([
                self.t[4 * c],
                self.t[4 * c + 1],
                self.t[4 * c + 2],
                self.t[4 * c + 3],
            ])
        };
        q(0).max(q(1)).max(q(2).max(q(3))).hmax()
    }
}

impl Chunk {
    pub(super) fn new() -> Self {
        Self {
            rays: CoRays16::new(),
            pre: LazyPre {
                pre: CoPre16::new(),
                ready: false,
            },
            best: Best {
                t: [f32::NEG_INFINITY; LANES],
                tri: [u32::MAX; LANES],
                u: [0.0; LANES],
                v: [0.0; LANES],
            },
            idx: [0; LANES],
            k: 0,
        }
    }

    /// Sets the chunk to the rays of `rect` `(x, y, w, h)` of `tile` (row-major), in place.
    pub(super) fn fill(&mut self, tile: &TileRays, (x0, y0, w, h): (u32, u32, u32, u32)) {
        // Straight into SoA form (lanes past the rectangle keep zero directions: inactive).
        let mut d = [[0.0; LANES]; 3];
        let mut k = 0;
        for y in y0..y0 + h {
            let row = (y * tile.width + x0) as usize;
            for (i, &v) in tile.dirs[row..row + w as usize].iter().enumerate() {
                d[0][k] = v.x;
                d[1][k] = v.y;
                d[2][k] = v.z;
                self.idx[k] = (row + i) as u32;
                k += 1;
            }
        }
        self.k = k;
        let lanes = if tile.t_max.is_nan() {
            0
        } else {
            (1u32 << k) - 1
        };
        self.rays.fill_soa(tile.origin, 0.0, &d, lanes);
        self.pre.ready = false;
        let active = self.rays.active;
        self.best.t = std::array::from_fn(|i| {
            if active >> i & 1 != 0 {
                tile.t_max
            } else {
                f32::NEG_INFINITY
            }
        });
        self.best.tri = [u32::MAX; LANES];
    }

    /// The tile indices of the chunk's lanes.
    #[inline]
    pub(super) fn lanes(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.idx[..self.k]
            .iter()
            .enumerate()
            .map(|(i, &x)| (i, x as usize))
    }

    /// Writes the chunk's hits, and `None` for its lanes that hit nothing, into `out` (by tile
    /// index): each ray's output is written once. `mesh` caches the last mesh found and its
    /// triangle range.
    pub(super) fn write_hits(
        &self,
        frame: &Frame,
        mesh: &mut (u32, Range<u32>),
        out: &mut [Option<Hit>],
    ) {
        let b = &self.best;
        for (i, o) in self.lanes() {
            let tri = b.tri[i];
            if tri == u32::MAX {
                out[o] = None;
                continue;
            }
            if !mesh.1.contains(&tri) {
                *mesh = frame.mesh_span(tri);
            }
            out[o] = Some(Hit {
                t: b.t[i],
                tri,
                mesh: mesh.0,
                u: b.u[i],
                v: b.v[i],
            });
        }
    }
}

/// Where a packet traversal finds a leaf's triangles, the set-up its chunks test them with, and
/// how much it widens the node boxes: the flat tree ([`FlatLeaves`]) stores its world-space
/// triangles in leaf order and culls with the rays it tests; a placed tree (`placed_packet.rs`)
/// culls with object-space rays and tests the frame's world triangles with the world rays.
pub(super) trait Leaves {
    /// Margin added to every side of every box (0: the boxes as stored).
    fn margin(&self) -> f32;
    /// The world vertices and the hit's triangle id of leaf entry `k` of `bvh`.
    fn tri(&self, bvh: &Bvh, k: usize) -> ([Vec3A; 3], u32);
    /// The watertight set-up of chunk `c` (`rays`, `own` its own lazy set-up).
    fn pre<'a>(&'a self, c: usize, rays: &CoRays16, own: &'a mut LazyPre) -> &'a CoPre16;
    /// The lanes of `hits` whose candidate hit on flat triangle `id` (world vertices `tv`) is
    /// part of the surface ([`keep_lanes`]: single-sided and masked materials), chunk `c`.
    fn keep(&self, c: usize, rays: &CoRays16, id: u32, tv: &[Vec3A; 3], hits: u32) -> u32;
}

/// The flat tree's leaves: triangles in leaf order, culled and tested with the same rays.
pub(super) struct FlatLeaves<'a>(pub(super) &'a Frame);

impl Leaves for FlatLeaves<'_> {
    #[inline(always)]
    fn keep(&self, _: usize, rays: &CoRays16, id: u32, tv: &[Vec3A; 3], hits: u32) -> u32 {
        keep_lanes(self.0, id, *tv, hits, |i| rays.lane_ray(i))
    }
    #[inline(always)]
    fn margin(&self) -> f32 {
        0.0
    }
    #[inline(always)]
    fn tri(&self, bvh: &Bvh, k: usize) -> ([Vec3A; 3], u32) {
        (bvh.verts[k], bvh.ids[k])
    }
    #[inline(always)]
    fn pre<'a>(&'a self, _: usize, rays: &CoRays16, own: &'a mut LazyPre) -> &'a CoPre16 {
        own.get(rays)
    }
}

/// `r` widened by `m` on every side (`m = 0`: unchanged, bit for bit).
#[inline(always)]
fn widen(mut r: RelBoxes, m: f32) -> RelBoxes {
    if m != 0.0 {
        for a in 0..3 {
            for j in 0..4 {
                r.lo[a][j] -= m;
                r.hi[a][j] += m;
            }
        }
    }
    r
}

/// The children of `mask` that some ray of the chunks from `from` on meets (robust slab test,
/// each lane's closest hit as `t_max`), and for each such child the first chunk that meets it.
#[inline]
fn first_active(ch: &[Chunk], from: usize, rel: &RelBoxes, mask: u32) -> (u32, [u8; 4]) {
    let mut first = [0u8; 4];
    let mut left = mask;
    for (c, chunk) in ch.iter().enumerate().skip(from) {
        if left == 0 {
            break;
        }
        let mut met = chunk.rays.meets4(&rel.lo, &rel.hi, left, &chunk.best.t);
        left &= !met;
        while met != 0 {
            first[met.trailing_zeros() as usize] = c as u8;
            met &= met - 1;
        }
    }
    (mask & !left, first)
}

/// Writes `None` for the rays of `rect` `(x, y, w, h)` of a tile `width` rays wide.
#[inline]
fn clear_rect(out: &mut [Option<Hit>], width: u32, (x0, y0, w, h): (u32, u32, u32, u32)) {
    for y in y0..y0 + h {
        let row = (y * width + x0) as usize;
        out[row..row + w as usize].fill(None);
    }
}

/// A stack entry: an inner node (`slot == NODE`) or the leaf in slot `slot` of node `node`,
/// with the first chunk that meets it and its entry bound.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Entry {
    node: u32,
    slot: u8,
    first: u8,
    enter: f32,
}

const NODE: u8 = u8::MAX;

impl Bvh {
    /// Closest hits of a tile of rays with a common origin; `out[i]` is the hit of
    /// `tile.dirs[i]`. Rays of an incomplete last row are traced one by one.
    pub fn trace_tile(
        &self,
        frame: &Frame,
        tile: &TileRays,
        out: &mut [Option<Hit>],
        s: &mut Counters,
    ) {
        let n = tile.dirs.len().min(out.len());
        if self.nodes.is_empty() || n == 0 || tile.width == 0 {
            out[..n].fill(None);
            return;
        }
        let w = tile.width;
        let h = (n / w as usize) as u32;
        let mut store = [Chunk::new(); MAX_CHUNKS];
        let mut stack = [Entry::default(); STACK];
        // The last hit's mesh and its triangle range (neighbouring rays mostly hit one mesh).
        let mut mesh = (0, 0..0);
        for py in (0..h).step_by(PACKET_EDGE as usize) {
            for px in (0..w).step_by(PACKET_EDGE as usize) {
                let pw = PACKET_EDGE.min(w - px);
                let ph = PACKET_EDGE.min(h - py);
                crate::count!(s, rays += pw * ph);
                // The packet's bounds straight from the tile's directions: a packet whose frustum
                // misses all of the root's children misses everything, and costs no chunk
                // set-up at all (its rays' outputs are written `None` once).
                let fr = PacketFrustum::of_rect(tile, (px, py, pw, ph));
                if let Some(f) = &fr {
                    let root = &self.nodes[0];
                    if f.cull4(root, tile.t_max).0 & root.occupied() == 0 {
                        clear_rect(out, w, (px, py, pw, ph));
                        continue;
                    }
                }
                let mut nc = 0;
                for by in (py..py + ph).step_by(4) {
                    for bx in (px..px + pw).step_by(4) {
                        let rect = (bx, by, 4.min(px + pw - bx), 4.min(py + ph - by));
                        store[nc].fill(tile, rect);
                        nc += 1;
                    }
                }
                let chunks = &mut store[..nc];
                self.trace_packet(chunks, fr.as_ref(), &mut stack, &FlatLeaves(frame), s);
                for c in chunks.iter() {
                    c.write_hits(frame, &mut mesh, out);
                }
            }
        }
        for (i, o) in out.iter_mut().enumerate().take(n).skip((w * h) as usize) {
            *o = self.intersect(frame, &tile.ray(i), s);
        }
    }

    /// One packet through the tree, leaves from `leaves`.
    pub(super) fn trace_packet<L: Leaves>(
        &self,
        ch: &mut [Chunk],
        fr: Option<&PacketFrustum>,
        stack: &mut [Entry; STACK],
        leaves: &L,
        s: &mut Counters,
    ) {
        let nc = ch.len();
        let mut cmax = [f32::NEG_INFINITY; MAX_CHUNKS];
        for (m, c) in cmax.iter_mut().zip(ch.iter()) {
            *m = c.best.max_t();
        }
        let mut max_t = cmax.iter().fold(f32::NEG_INFINITY, |a, &b| a.max(b));
        if nc == 0 || max_t.is_nan() || max_t < 0.0 {
            return;
        }
        let origin = ch[0].rays.origin;
        stack[0] = Entry {
            node: 0,
            slot: NODE,
            first: 0,
            enter: 0.0,
        };
        let mut sp = 1usize;
        while sp > 0 {
            sp -= 1;
            let e = stack[sp];
            // Beyond every lane's closest hit by more than the entry pad (`docs/bvh.md`).
            if e.enter > max_t * ENTRY_PAD {
                continue;
            }
            if e.slot != NODE {
                if self.leaf(ch, e, &mut cmax, leaves) {
                    max_t = cmax.iter().fold(f32::NEG_INFINITY, |a, &b| a.max(b));
                }
                continue;
            }
            crate::count!(s, steps += 1);
            let n = &self.nodes[e.node as usize];
            let rel = widen(n.relative(origin), leaves.margin());
            let (mask, enter) = match fr {
                Some(f) => f.cull4_rel(&rel, max_t),
                None => (0xf, F32x4::splat(0.0)),
            };
            let (mask, first) = first_active(ch, e.first as usize, &rel, mask & n.occupied());
            let enter = enter.to_array();
            let mut items = [Entry::default(); 4];
            let mut k = 0;
            for j in (0..4).filter(|&j| mask >> j & 1 != 0) {
                let (node, slot) = if n.is_leaf(j) {
                    (e.node, j as u8)
                } else {
                    (n.link[j], NODE)
                };
                let item = Entry {
                    node,
                    slot,
                    first: first[j],
                    enter: enter[j],
                };
                // Insertion by decreasing entry bound: the nearest child is popped first.
                let mut i = k;
                while i > 0 && items[i - 1].enter < item.enter {
                    items[i] = items[i - 1];
                    i -= 1;
                }
                items[i] = item;
                k += 1;
            }
            stack[sp..sp + k].copy_from_slice(&items[..k]);
            sp += k;
        }
    }

    /// The leaf of entry `e` against the chunks from its first active one; true when a hit
    /// changed (`cmax` keeps each chunk's largest `t`).
    fn leaf<L: Leaves>(
        &self,
        ch: &mut [Chunk],
        e: Entry,
        cmax: &mut [f32; MAX_CHUNKS],
        leaves: &L,
    ) -> bool {
        let n = &self.nodes[e.node as usize];
        let j = e.slot as usize;
        let b = n.child_box(j);
        let origin = ch[0].rays.origin;
        let (mut lo, mut hi) = (b.min - origin, b.max - origin);
        let m = leaves.margin();
        if m != 0.0 {
            lo -= Vec3A::splat(m);
            hi += Vec3A::splat(m);
        }
        let (lo, hi) = (lo.to_array(), hi.to_array());
        let r = n.link[j] as usize..(n.link[j] + n.count[j]) as usize;
        let mut changed = false;
        let first = e.first as usize;
        let mut h = TriN {
            hit: 0,
            t: [0.0; LANES],
            u: [0.0; LANES],
            v: [0.0; LANES],
        };
        let chunks = ch[first..].iter_mut().zip(cmax[first..].iter_mut());
        for (c, (chunk, cm)) in chunks.enumerate() {
            let Chunk {
                rays, pre, best, ..
            } = chunk;
            let lanes = rays.hits_rel(lo, hi, &best.t);
            if lanes == 0 {
                continue;
            }
            let pre = leaves.pre(first + c, rays, pre);
            let mut hit_here = false;
            for k in r.clone() {
                let (tv, id) = leaves.tri(self, k);
                let mut hm = pre.tri(tv, &best.t, lanes, &mut h);
                // Degenerate in this frame (the tree is refitted): the reference never hits it.
                if hm != 0 && is_degenerate(tv[0], tv[1], tv[2]) {
                    continue;
                }
                if hm != 0 {
                    hm = leaves.keep(first + c, rays, id, &tv, hm);
                }
                while hm != 0 {
                    let i = hm.trailing_zeros() as usize;
                    hm &= hm - 1;
                    hit_here |= best.offer(i, id, &h);
                }
            }
            if hit_here {
                *cm = best.max_t();
                changed = true;
            }
        }
        changed
    }
}
