//! Packets of 16-ray chunks through trees built in **object space** and placed in the world by
//! an affine map per frame (the rigid instances of a two-level scene), on the packet traversal
//! of `packet.rs` (Wald, Boulos, Shirley 2007, §3: interval frustum culling, first-active-ray
//! tracking) with two rays per lane:
//!
//! * **culling** with the object-space image of the chunk: one common origin
//!   `o' = fl₃₂(L⁻¹(o − t))` (an affine map keeps a common origin common), computed once per
//!   instance and tile, and the 16 directions `d' = L⁻¹d` mapped four lanes at a time
//!   ([`transform_dirs16`]); every node box widened on each side by the instance's margin `m`
//!   (`docs/instances.md`), so the transformed slab test never misses a box holding a
//!   triangle the world ray hits;
//! * **testing** each leaf's triangles in world space, with the frame's posed vertices and the
//!   world chunk's own watertight set-up (made once per chunk and shared by every instance), so
//!   a hit is bit for bit what the flat structures find, accepted by [`Best::offer`] with the
//!   flat triangle id (tie rule: smaller `t`, then smaller id).
//!
//! A [`TilePacket`] holds one packet's world chunks and their closest hits so far (seeded from
//! the hits of the parts traced before), and is traced through one instance after the other.
//! World lanes whose object direction is not a valid ray direction (it underflowed to zero or
//! overflowed) are returned to the caller, which traces them one by one.

use super::build::STACK;
use super::frustum::PacketFrustum;
use super::node::RelBoxes;
use super::packet::{Best, Chunk, Entry, LazyPre, Leaves, MAX_CHUNKS, PACKET_EDGE};
use super::Bvh;
use crate::accel::{Counters, TileRays};
use crate::math::{Aabb, Hit};
use crate::scene::hit_filter::keep_lanes;
use crate::scene::Frame;
use crate::simd::{transform_dirs16, CoPre16, CoRays16};
use glam::Vec3A;

/// Lane masks of a packet's chunks (bit `i` of entry `c`: lane `i` of chunk `c`).
pub(crate) type PacketLanes = [u32; MAX_CHUNKS];

/// One packet of a tile (at most `PACKET_EDGE²` rays with the tile's origin), with each ray's
/// closest hit so far, traced through placed trees one after the other.
pub(crate) struct TilePacket {
    world: [Chunk; MAX_CHUNKS],
    obj: [Chunk; MAX_CHUNKS],
    n: usize,
    /// The world rays' interval bounds (`None`: no valid ray).
    frustum: Option<PacketFrustum>,
    stack: [Entry; STACK],
}

/// World boxes (instance or part bounds) taken relative to a tile's origin, four per group, for
/// [`TilePacket::cull`].
#[derive(Debug, Default)]
pub(crate) struct BoxGroups(Vec<RelBoxes>);

impl BoxGroups {
    /// Sets the groups to `boxes` minus `origin` (the last group padded with empty boxes).
    pub(crate) fn set(&mut self, origin: Vec3A, boxes: impl Iterator<Item = Aabb>) {
        self.0.clear();
        let empty = RelBoxes {
            lo: [[f32::INFINITY; 4]; 3],
            hi: [[f32::NEG_INFINITY; 4]; 3],
        };
        for (i, b) in boxes.enumerate() {
            if i % 4 == 0 {
                self.0.push(empty);
            }
            let (lo, hi) = ((b.min - origin).to_array(), (b.max - origin).to_array());
            if let Some(g) = self.0.last_mut() {
                for a in 0..3 {
                    g.lo[a][i % 4] = lo[a];
                    g.hi[a][i % 4] = hi[a];
                }
            }
        }
    }

    /// Groups held.
    pub(crate) fn len(&self) -> usize {
        self.0.len()
    }
}

/// An instance's object space seen from a tile's origin: the object-space origin, the rows of
/// `L⁻¹` in f32 and the box margin.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PlacedOrigin {
    pub(crate) origin: Vec3A,
    pub(crate) rows: [[f32; 3]; 3],
    pub(crate) margin: f32,
}

/// The packets of a tile's whole rows, as rectangles `(x, y, w, h)`.
pub(crate) fn packet_rects(tile: &TileRays) -> impl Iterator<Item = (u32, u32, u32, u32)> {
    let w = tile.width;
    let h = tile.height();
    let e = PACKET_EDGE;
    (0..h).step_by(e as usize).flat_map(move |y| {
        (0..w)
            .step_by(e as usize)
            .map(move |x| (x, y, e.min(w - x), e.min(h - y)))
    })
}

impl TilePacket {
    /// An empty packet.
    pub(crate) fn new() -> Self {
        Self {
            world: [Chunk::new(); MAX_CHUNKS],
            obj: [Chunk::new(); MAX_CHUNKS],
            n: 0,
            frustum: None,
            stack: [Entry::default(); STACK],
        }
    }

    /// Sets the packet to the rays of `rect` of `tile`, each ray's closest hit so far from
    /// `out` (by tile index).
    pub(crate) fn fill(
        &mut self,
        tile: &TileRays,
        (px, py, pw, ph): (u32, u32, u32, u32),
        out: &[Option<Hit>],
    ) {
        let mut n = 0;
        for by in (py..py + ph).step_by(4) {
            for bx in (px..px + pw).step_by(4) {
                let c = &mut self.world[n];
                c.fill(tile, (bx, by, 4.min(px + pw - bx), 4.min(py + ph - by)));
                for i in 0..c.k {
                    if let Some(h) = out[c.idx[i] as usize].filter(|_| c.rays.active >> i & 1 != 0)
                    {
                        seed(&mut c.best, i, &h);
                    }
                }
                n += 1;
            }
        }
        self.n = n;
        let chunks = self.world[..n].iter().map(|c| (&c.rays.d, c.rays.active));
        self.frustum = PacketFrustum::from_chunks(tile.origin, chunks);
    }

    /// The boxes of group `g` that some ray of the packet may meet within its closest hit so
    /// far (bit `j`: box `4g + j`; conservative, the packet's interval bounds); 0 when no ray
    /// is valid.
    pub(crate) fn cull(&self, groups: &BoxGroups, g: usize) -> u32 {
        let max_t = self.world[..self.n]
            .iter()
            .fold(f32::NEG_INFINITY, |m, c| m.max(c.best.max_t()));
        match (&self.frustum, groups.0.get(g)) {
            (Some(f), Some(r)) if max_t >= 0.0 => f.cull4_rel(r, max_t).0 & 0xf,
            _ => 0,
        }
    }

    /// Per chunk, the lanes whose world ray meets `b` within its closest hit so far.
    pub(crate) fn world_lanes(&self, b: &Aabb) -> PacketLanes {
        let mut m = [0; MAX_CHUNKS];
        for (l, c) in m.iter_mut().zip(&self.world[..self.n]) {
            *l = c.rays.hits(b, &c.best.t);
        }
        m
    }

    /// Calls `f(tile index, closest hit so far)` for each lane of `lanes`, keeping what it
    /// leaves in the hit (its `mesh` is set on [`TilePacket::write`]).
    pub(crate) fn each_lane(
        &mut self,
        lanes: &PacketLanes,
        mut f: impl FnMut(usize, &mut Option<Hit>),
    ) {
        for (c, &m) in self.world[..self.n].iter_mut().zip(lanes) {
            if m == 0 {
                continue;
            }
            for i in (0..c.k).filter(|&i| m >> i & 1 != 0) {
                let b = &mut c.best;
                let mut h = (b.tri[i] != u32::MAX).then_some(Hit {
                    t: b.t[i],
                    tri: b.tri[i],
                    mesh: 0,
                    u: b.u[i],
                    v: b.v[i],
                });
                f(c.idx[i] as usize, &mut h);
                if let Some(h) = h {
                    seed(b, i, &h);
                }
            }
        }
    }

    /// Writes the packet's hits into `out` (by tile index), with their meshes from `frame`.
    pub(crate) fn write(&self, frame: &Frame, out: &mut [Option<Hit>]) {
        let mut mesh = (0, 0..0);
        for c in &self.world[..self.n] {
            c.write_hits(frame, &mut mesh, out);
        }
    }
}

/// Sets lane `i` of `b` to the hit `h`.
fn seed(b: &mut Best, i: usize, h: &Hit) {
    b.t[i] = h.t;
    b.tri[i] = h.tri;
    b.u[i] = h.u;
    b.v[i] = h.v;
}

/// The leaves of a placed tree: the frame's world triangles `first_tri + k`, tested with the
/// world chunks' set-up.
struct PlacedLeaves<'a> {
    world: &'a [Chunk],
    frame: &'a Frame,
    first_tri: u32,
    margin: f32,
}

impl Leaves for PlacedLeaves<'_> {
    #[inline(always)]
    fn keep(&self, c: usize, _: &CoRays16, id: u32, tv: &[Vec3A; 3], hits: u32) -> u32 {
        // The world chunk's rays: the filter decides in world space, like every structure.
        keep_lanes(self.frame, id, *tv, hits, |i| {
            self.world[c].rays.lane_ray(i)
        })
    }
    #[inline(always)]
    fn margin(&self) -> f32 {
        self.margin
    }
    #[inline(always)]
    fn tri(&self, bvh: &Bvh, k: usize) -> ([Vec3A; 3], u32) {
        let id = self.first_tri + bvh.ids[k];
        (self.frame.tri(id), id)
    }
    #[inline(always)]
    fn pre<'a>(&'a self, c: usize, _: &CoRays16, _: &'a mut LazyPre) -> &'a CoPre16 {
        &self.world[c].pre.pre
    }
}

/// The leaves of a world-space tree over a part of the frame (a bottom level of a two-level
/// scene): its own leaf-ordered copies of the vertices, its triangle `k` the frame's `ids[k]`.
struct PartLeaves<'a> {
    ids: &'a [u32],
    /// The flat frame (its filter is indexed by flat ids).
    frame: &'a Frame,
}

impl Leaves for PartLeaves<'_> {
    #[inline(always)]
    fn keep(&self, _: usize, rays: &CoRays16, id: u32, tv: &[Vec3A; 3], hits: u32) -> u32 {
        keep_lanes(self.frame, id, *tv, hits, |i| rays.lane_ray(i))
    }
    #[inline(always)]
    fn margin(&self) -> f32 {
        0.0
    }
    #[inline(always)]
    fn tri(&self, bvh: &Bvh, k: usize) -> ([Vec3A; 3], u32) {
        let id = bvh.ids[k];
        (
            bvh.verts[k],
            self.ids.get(id as usize).copied().unwrap_or(id),
        )
    }
    #[inline(always)]
    fn pre<'a>(&'a self, _: usize, rays: &CoRays16, own: &'a mut LazyPre) -> &'a CoPre16 {
        own.get(rays)
    }
}

impl Bvh {
    /// Traces packet `pk` through this world-space tree, whose triangle `k` is the frame's
    /// triangle `ids[k]` (increasing, so the tie rule decides as on flat ids); closer hits
    /// replace the packet's.
    pub(crate) fn trace_part(
        &self,
        flat: &Frame,
        pk: &mut TilePacket,
        ids: &[u32],
        s: &mut Counters,
    ) {
        if self.nodes.is_empty() || pk.n == 0 {
            return;
        }
        let leaves = PartLeaves { ids, frame: flat };
        let fr = pk.frustum;
        self.trace_packet(
            &mut pk.world[..pk.n],
            fr.as_ref(),
            &mut pk.stack,
            &leaves,
            s,
        );
    }

    /// Traces the lanes `lanes` of packet `pk` through this object-space tree placed as `place`
    /// seen from the packet's origin, its triangle `k` being the frame's triangle
    /// `first_tri + k`; closer hits replace the packet's. Returns the lanes of `lanes` whose
    /// object-space direction is not valid (not traced: the caller traces them one by one).
    pub(crate) fn trace_placed(
        &self,
        pk: &mut TilePacket,
        frame: &Frame,
        first_tri: u32,
        place: &PlacedOrigin,
        lanes: &PacketLanes,
        s: &mut Counters,
    ) -> PacketLanes {
        let mut left = [0; MAX_CHUNKS];
        let n = pk.n;
        if self.nodes.is_empty() {
            return left;
        }
        let mut any = false;
        for c in 0..n {
            let (w, o) = (&mut pk.world[c], &mut pk.obj[c]);
            o.rays.origin = place.origin;
            o.rays.active = 0;
            o.best.t = [f32::NEG_INFINITY; 16];
            if lanes[c] == 0 {
                continue;
            }
            let d = transform_dirs16(&place.rows, &w.rays.d);
            o.rays.fill_soa(place.origin, w.rays.t_min, &d, lanes[c]);
            left[c] = lanes[c] & !o.rays.active;
            let act = o.rays.active;
            if act == 0 {
                continue;
            }
            any = true;
            w.pre.get(&w.rays);
            o.best = w.best;
            for i in (0..16).filter(|&i| act >> i & 1 == 0) {
                o.best.t[i] = f32::NEG_INFINITY;
            }
        }
        if !any {
            return left;
        }
        let obj = &mut pk.obj[..n];
        let fr = PacketFrustum::from_chunks(
            place.origin,
            obj.iter().map(|c| (&c.rays.d, c.rays.active)),
        );
        let leaves = PlacedLeaves {
            world: &pk.world[..n],
            frame,
            first_tri,
            margin: place.margin,
        };
        self.trace_packet(obj, fr.as_ref(), &mut pk.stack, &leaves, s);
        for (w, o) in pk.world[..n].iter_mut().zip(&pk.obj[..n]) {
            let act = o.rays.active;
            for i in (0..16).filter(|&i| act >> i & 1 != 0) {
                w.best.t[i] = o.best.t[i];
                w.best.tri[i] = o.best.tri[i];
                w.best.u[i] = o.best.u[i];
                w.best.v[i] = o.best.v[i];
            }
        }
        left
    }
}
