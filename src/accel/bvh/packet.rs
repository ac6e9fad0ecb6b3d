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
//! * **Leaves**: each chunk from the first active one is slab-tested against the leaf's box, and
//!   only the chunks with a ray inside test the leaf's triangles (watertight kernel
//!   [`intersect_tri_n`], bit for bit the scalar kernel), keeping hits by the tie rule of
//!   [`Hit::closer_than`]. SIMD runs over the packet's rays; divergent rays simply drop out of
//!   chunks (their lanes' intervals miss), so no explicit sub-packets are formed.

use super::build::STACK;
use super::frustum::PacketFrustum;
use super::Bvh;
use crate::accel::kdtree::block_rays;
use crate::accel::{Counters, TileRays};
use crate::math::Hit;
use crate::scene::Frame;
use crate::simd::{intersect_tri_n, slab_n, RayN, RayPreN};

/// Lanes of a chunk (a 4×4 block of rays).
const LANES: usize = 16;
/// Edge of a packet in rays.
const PACKET_EDGE: u32 = 16;
/// Chunks of a full packet.
const MAX_CHUNKS: usize = ((PACKET_EDGE / 4) * (PACKET_EDGE / 4)) as usize;

/// A chunk of a packet: its rays, the watertight precomputation, the closest hits so far
/// (`t` starts at the lane's `t_max`, `-inf` in inactive lanes; `tri == u32::MAX`: none) and
/// the lanes' indices in the tile.
#[derive(Clone, Copy, Debug)]
struct Chunk {
    rays: RayN<LANES>,
    pre: RayPreN<LANES>,
    t: [f32; LANES],
    tri: [u32; LANES],
    u: [f32; LANES],
    v: [f32; LANES],
    idx: [usize; LANES],
    k: usize,
}

impl Chunk {
    fn new(tile: &TileRays, rect: (u32, u32, u32, u32)) -> Self {
        let (rays, idx, k) = block_rays(tile, rect);
        let t = std::array::from_fn(|i| {
            if rays.active >> i & 1 != 0 {
                rays.t_max[i]
            } else {
                f32::NEG_INFINITY
            }
        });
        Self {
            pre: RayPreN::new(&rays),
            rays,
            t,
            tri: [u32::MAX; LANES],
            u: [0.0; LANES],
            v: [0.0; LANES],
            idx,
            k,
        }
    }

    /// The largest `t` any lane still accepts.
    #[inline]
    fn max_t(&self) -> f32 {
        self.t.iter().fold(f32::NEG_INFINITY, |a, &b| a.max(b))
    }
}

/// A stack entry: an inner node (`slot == NODE`) or the leaf in slot `slot` of node `node`,
/// with the first chunk that meets it and its entry bound.
#[derive(Clone, Copy, Debug, Default)]
struct Entry {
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
        out[..n].fill(None);
        if self.nodes.is_empty() || n == 0 || tile.width == 0 {
            return;
        }
        let w = tile.width;
        let h = (n / w as usize) as u32;
        let mut chunks: Vec<Chunk> = Vec::with_capacity(MAX_CHUNKS);
        for py in (0..h).step_by(PACKET_EDGE as usize) {
            for px in (0..w).step_by(PACKET_EDGE as usize) {
                let pw = PACKET_EDGE.min(w - px);
                let ph = PACKET_EDGE.min(h - py);
                chunks.clear();
                for by in (py..py + ph).step_by(4) {
                    for bx in (px..px + pw).step_by(4) {
                        let rect = (bx, by, 4.min(px + pw - bx), 4.min(py + ph - by));
                        chunks.push(Chunk::new(tile, rect));
                    }
                }
                let dirs = (py..py + ph).flat_map(|y| {
                    let r = (y * w + px) as usize;
                    tile.dirs[r..r + pw as usize].iter().copied()
                });
                let fr = PacketFrustum::new(tile.origin, dirs);
                crate::count!(s, rays += pw * ph);
                self.trace_packet(&mut chunks, fr.as_ref(), s);
                for c in &chunks {
                    for i in 0..c.k {
                        if c.tri[i] != u32::MAX {
                            out[c.idx[i]] = Some(Hit {
                                t: c.t[i],
                                tri: c.tri[i],
                                mesh: frame.mesh_of(c.tri[i]),
                                u: c.u[i],
                                v: c.v[i],
                            });
                        }
                    }
                }
            }
        }
        for (i, o) in out.iter_mut().enumerate().take(n).skip((w * h) as usize) {
            *o = self.intersect(frame, &tile.ray(i), s);
        }
    }

    /// One packet through the tree.
    fn trace_packet(&self, ch: &mut [Chunk], fr: Option<&PacketFrustum>, s: &mut Counters) {
        let nc = ch.len();
        let mut max_t = ch.iter().fold(f32::NEG_INFINITY, |a, c| a.max(c.max_t()));
        if nc == 0 || max_t.is_nan() || max_t < 0.0 {
            return;
        }
        let mut stack = [Entry::default(); STACK];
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
            if e.enter > max_t {
                continue;
            }
            if e.slot != NODE {
                if self.leaf(ch, e) {
                    max_t = ch.iter().fold(f32::NEG_INFINITY, |a, c| a.max(c.max_t()));
                }
                continue;
            }
            crate::count!(s, steps += 1);
            let n = &self.nodes[e.node as usize];
            let (mut mask, enter) = match fr {
                Some(f) => f.cull4(n, max_t),
                None => (0xf, crate::simd::F32x4::splat(0.0)),
            };
            mask &= n.occupied();
            let enter = enter.to_array();
            let mut items = [Entry::default(); 4];
            let mut k = 0;
            while mask != 0 {
                let j = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                let b = n.child_box(j);
                let Some(first) =
                    (e.first as usize..nc).find(|&c| slab_n(&ch[c].rays, &b, &ch[c].t).hit != 0)
                else {
                    continue;
                };
                let item = if n.is_leaf(j) {
                    Entry {
                        node: e.node,
                        slot: j as u8,
                        first: first as u8,
                        enter: enter[j],
                    }
                } else {
                    Entry {
                        node: n.link[j],
                        slot: NODE,
                        first: first as u8,
                        enter: enter[j],
                    }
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
    /// changed.
    fn leaf(&self, ch: &mut [Chunk], e: Entry) -> bool {
        let n = &self.nodes[e.node as usize];
        let j = e.slot as usize;
        let b = n.child_box(j);
        let r = n.link[j] as usize..(n.link[j] + n.count[j]) as usize;
        let tris = &self.verts[r.clone()];
        let ids = &self.ids[r];
        let mut changed = false;
        for c in ch[e.first as usize..].iter_mut() {
            let m = slab_n(&c.rays, &b, &c.t).hit;
            if m == 0 {
                continue;
            }
            let mut tmax: [f32; LANES] = std::array::from_fn(|i| {
                if m >> i & 1 != 0 {
                    c.t[i]
                } else {
                    f32::NEG_INFINITY
                }
            });
            for (tv, &id) in tris.iter().zip(ids) {
                let h = intersect_tri_n(&c.pre, tv[0], tv[1], tv[2], &tmax);
                let mut hm = h.hit;
                while hm != 0 {
                    let i = hm.trailing_zeros() as usize;
                    hm &= hm - 1;
                    let t = h.t[i];
                    if t < c.t[i] || (t == c.t[i] && id < c.tri[i]) {
                        c.t[i] = t;
                        c.tri[i] = id;
                        c.u[i] = h.u[i];
                        c.v[i] = h.v[i];
                        tmax[i] = t;
                        changed = true;
                    }
                }
            }
        }
        changed
    }
}
