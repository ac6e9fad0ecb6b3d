//! Coherent grid traversal (Wald, Ize, Kensler, Knoll, Parker, "Ray Tracing Animated Scenes using
//! Coherent Grid Traversal", SIGGRAPH 2006): a packet walks the grid slice by slice along its
//! dominant axis `K`, visiting every cell of the rectangle its frustum covers in the slice.
//!
//! In grid coordinates with `ζ = s_K·z` (`s_K` the common sign of the rays' `d_K`), ray `r` is at
//! `u_r(ζ) = a_r + (ζ − ζ_ref)·σ_r` with slope `σ_r = d_U / |d_K|`, so over `ζ ∈ [ζ_a, ζ_b]` the
//! packet covers `u ∈ [min a + min(δ_a·σ_min, δ_b·σ_min), max a + max(δ_a·σ_max, δ_b·σ_max)]`
//! (`δ = ζ − ζ_ref ≥ 0`), exact for a common origin (`a_r` = the origin's `u`), conservative
//! otherwise; likewise for `V`. The slopes are bounded lane-parallel in f32 and widened by
//! `1e-5·(1 + |σ|)`; the packet's `ζ` range is the part of the grid's `K` extent where both
//! rectangles overlap the grid (each bound is linear in `δ`), so a packet that misses the grid
//! costs only its set-up. Each slice costs one multiply-add per bound (direct evaluation, so
//! rounding never accumulates); the rectangle is then cut to the slice's *occupancy rectangle*
//! (the bounding rectangle of its non-empty cells, recorded by the rebuild), so slices with
//! nothing in the packet's reach cost a few comparisons and empty margins are never visited.
//!
//! **Frustum culling** (common origin only): the four side planes `a_U ≥ σ_min·b`,
//! `a_U ≤ σ_max·b` and the same in `V` (`a = p − o`, `b = s_K·a_K`) as plane normals tested
//! lane-parallel, one lane per plane; a triangle is culled when its three vertices are out of the
//! same plane. A surviving triangle whose vertices all lie in front of the origin is then culled
//! per *group* by slope rectangles: its vertices' slopes `a_U/b, a_V/b` bound its central
//! projection, and only the groups whose (widened) slope rectangle meets that bound are tested
//! (the same test as the side planes, as a quotient; four groups per SIMD comparison). Others
//! are culled against the side planes of each *sub-packet* (four consecutive 4-ray groups).
//! Survivors are tested against the group's live rays four at a time
//! ([`intersect_tri4`](crate::simd::intersect_tri4), lane by lane equal to the scalar kernel;
//! with the vertex permutation of the watertight test done once per triangle when the whole
//! packet shares it, [`intersect_tri4_permuted`](crate::simd::intersect_tri4_permuted), and for
//! a common origin the vertices taken relative to it once per triangle too,
//! [`intersect_tri4_shared`](crate::simd::intersect_tri4_shared)). Live groups and culled
//! sub-packets are bitmasks (a packet has at most 64 groups), so a triangle's tests visit only
//! the surviving groups. **Mailboxing**: one stamp per packet. Packets whose rays have no common
//! sign on any axis fall back to per-ray DDA.
//!
//! This file holds the packet's rays ([`Group`], [`PacketBuf`]), how tiles and ray quadruples
//! become packets, and the culling tests; `packet_walk.rs` walks one packet, phase by phase, and
//! retires its rays.

use super::packet_walk::run_packet;
use super::traverse::intersect_dda;
use super::{Grid, GridScratch};
use crate::accel::TileRays;
use crate::math::{Hit, Ray};
use crate::scene::Frame;
use crate::simd::{dirs_soa, F32x4, M32x4, RayPre4};
use glam::Vec3A;
use std::ops::Range;

/// Four rays of a packet in SoA form, with their closest hits so far.
#[derive(Clone, Copy, Debug)]
pub(super) struct Group {
    pub(super) pre: RayPre4,
    /// Per-lane upper bound: the ray's `t_max`, then its best hit's `t`; `-inf` once retired
    /// (and in inactive lanes).
    pub(super) t_max: F32x4,
    pub(super) o: [[f32; 4]; 3],
    pub(super) d: [[f32; 4]; 3],
    pub(super) t_min: [f32; 4],
    pub(super) t_end: [f32; 4],
    /// The last slice (walk order, 0 = first) each lane may still need.
    pub(super) last: [i32; 4],
    /// `min(last)` over the live lanes (`i32::MAX` when none is live).
    pub(super) retire_at: i32,
    /// Lanes still walking.
    pub(super) live: u32,
    /// Lanes holding a valid ray.
    pub(super) active: u32,
    /// Lanes with a hit, and the hit.
    pub(super) hit: u32,
    pub(super) t: [f32; 4],
    pub(super) tri: [u32; 4],
    pub(super) u: [f32; 4],
    pub(super) v: [f32; 4],
    /// Output slot of each filled lane; `len` lanes are filled (valid or not).
    pub(super) slot: [u32; 4],
    pub(super) len: u8,
}

impl Group {
    fn empty() -> Group {
        Group {
            pre: RayPre4::default(),
            t_max: F32x4::splat(f32::NEG_INFINITY),
            o: [[0.0; 4]; 3],
            d: [[0.0; 4]; 3],
            t_min: [0.0; 4],
            t_end: [f32::NEG_INFINITY; 4],
            last: [0; 4],
            retire_at: i32::MAX,
            live: 0,
            active: 0,
            hit: 0,
            t: [0.0; 4],
            tri: [0; 4],
            u: [0.0; 4],
            v: [0.0; 4],
            slot: [0; 4],
            len: 0,
        }
    }

    /// Adds ray `ray` for output `slot` (the group must have room).
    #[inline]
    fn push(&mut self, ray: &Ray, slot: u32) {
        let i = self.len as usize;
        for a in 0..3 {
            self.o[a][i] = ray.origin[a];
            self.d[a][i] = ray.dir[a];
        }
        self.t_min[i] = ray.t_min;
        self.t_end[i] = ray.t_max;
        self.active |= (ray.is_valid() as u32) << i;
        self.slot[i] = slot;
        self.len += 1;
    }

    /// Makes this a sealed group of `n ≤ 4` rays from the common origin `o` (already checked:
    /// finite, and `t_max` not NaN) with directions `d[..n]` and output slots `slot[..n]`, set
    /// up lane-parallel: transposed to SoA, each direction checked (finite, non-zero). Writes
    /// the fields in place; `pre` is left for [`Group::prepare`], which runs before any test.
    #[inline]
    fn set_dirs(&mut self, o: Vec3A, d: &[Vec3A; 4], n: usize, slot: [u32; 4], t_max: f32) {
        let ([dx, dy, dz], valid) = dirs_soa(d);
        let active = valid.bitmask() & ((1u32 << n) - 1);
        let act = M32x4::from_bits(active);
        self.t_max = F32x4::select(act, F32x4::splat(t_max), F32x4::splat(f32::NEG_INFINITY));
        self.o = [[o.x; 4], [o.y; 4], [o.z; 4]];
        self.d = [dx.to_array(), dy.to_array(), dz.to_array()];
        self.t_min = [0.0; 4];
        self.t_end = [t_max; 4];
        self.retire_at = i32::MAX;
        self.live = 0;
        self.active = active;
        self.hit = 0;
        self.slot = slot;
        self.len = n as u8;
    }

    /// Finishes the set-up once all lanes are pushed.
    #[inline]
    fn seal(&mut self) {
        let act = M32x4::from_bits(self.active);
        let f = F32x4::from_array;
        self.t_max = F32x4::select(act, f(self.t_end), F32x4::splat(f32::NEG_INFINITY));
        self.hit = 0;
        self.live = 0;
    }

    /// The watertight set-up of the four lanes (deferred until the packet meets a triangle:
    /// packets that only cross empty cells, or miss the grid, never pay for it).
    #[inline]
    pub(super) fn prepare(&mut self) {
        let f = F32x4::from_array;
        self.pre = RayPre4::from_soa(
            [f(self.o[0]), f(self.o[1]), f(self.o[2])],
            [f(self.d[0]), f(self.d[1]), f(self.d[2])],
            f(self.t_min),
            M32x4::from_bits(self.active),
        );
    }

    #[inline]
    pub(super) fn ray(&self, i: usize) -> Ray {
        Ray {
            origin: Vec3A::new(self.o[0][i], self.o[1][i], self.o[2][i]),
            dir: Vec3A::new(self.d[0][i], self.d[1][i], self.d[2][i]),
            t_min: self.t_min[i],
            t_max: self.t_end[i],
        }
    }

    #[inline]
    fn result(&self, i: usize) -> Option<Hit> {
        (self.hit >> i & 1 != 0).then(|| Hit {
            t: self.t[i],
            tri: self.tri[i],
            mesh: 0,
            u: self.u[i],
            v: self.v[i],
        })
    }
}

/// Reused packet buffers (in the thread's scratch).
#[derive(Clone, Debug, Default)]
pub(crate) struct PacketBuf {
    pub(super) groups: Vec<Group>,
    /// Widened world slopes `[σu_min, σu_max, σv_min, σv_max]` of each four groups.
    pub(super) sub: Vec<[f32; 4]>,
    /// Side planes of each four groups (culling packets of more than four groups).
    pub(super) sub_planes: Vec<Planes>,
    /// Widened world slopes of each group, four groups a [`SlopeRects`].
    pub(super) rects: Vec<SlopeRects>,
    /// The same of each four groups (the union of theirs), sixteen groups a [`SlopeRects`].
    pub(super) sub_rects: Vec<SlopeRects>,
}

/// The widened world-slope rectangles `σu ∈ [lo_u, hi_u]`, `σv ∈ [lo_v, hi_v]` of four groups,
/// one lane per group (an empty group: an empty rectangle).
#[derive(Clone, Copy, Debug)]
pub(super) struct SlopeRects {
    pub(super) lo_u: F32x4,
    pub(super) hi_u: F32x4,
    pub(super) lo_v: F32x4,
    pub(super) hi_v: F32x4,
}

impl SlopeRects {
    /// The lanes whose rectangle meets the closed rectangle `r` (`[lo_u, hi_u, lo_v, hi_v]`,
    /// each broadcast).
    #[inline(always)]
    fn meet(&self, r: &[F32x4; 4]) -> u32 {
        let ok = self.hi_u.cmpge(r[0])
            & self.lo_u.cmple(r[1])
            & self.hi_v.cmpge(r[2])
            & self.lo_v.cmple(r[3]);
        ok.bitmask()
    }

    /// Lane `j` holds `r[j]` (missing lanes: empty rectangles).
    pub(super) fn from_rects(r: &[[f32; 4]]) -> Self {
        let e = [
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::INFINITY,
            f32::NEG_INFINITY,
        ];
        let lane = |i: usize| F32x4::from_array(std::array::from_fn(|j| r.get(j).unwrap_or(&e)[i]));
        Self {
            lo_u: lane(0),
            hi_u: lane(1),
            lo_v: lane(2),
            hi_v: lane(3),
        }
    }
}

/// The smallest slope rectangle `[lo_u, hi_u, lo_v, hi_v]` holding every one of `rs` (empty,
/// `[+∞, −∞, +∞, −∞]`, for none).
pub(super) fn rect_union(rs: &[[f32; 4]]) -> [f32; 4] {
    let empty = [
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::INFINITY,
        f32::NEG_INFINITY,
    ];
    rs.iter().fold(empty, |a, b| {
        [
            a[0].min(b[0]),
            a[1].max(b[1]),
            a[2].min(b[2]),
            a[3].max(b[3]),
        ]
    })
}

/// The rectangle `[min τu, max τu, min τv, max τv]` of the slopes `τ = a_U / b, a_V / b`
/// (`a = p − o`, `b = s_K·a_K`) of the triangle's vertices, when all three lie in front of the
/// origin along the walk (`b > 0`; otherwise `None`). The central projection then maps the
/// triangle into this rectangle, and a ray of slope `σ` outside it cannot hit the triangle:
/// for vertices in front, "all three outside the side plane `a_U ≥ σ_min·b`" is `max τu <
/// σ_min`, so the rectangle test is the plane test of [`Planes`] computed as a quotient (a few
/// ulps either way, far inside the slopes' `1e-5` widening; `τ` is `a·fl(1/b)`).
#[inline(always)]
pub(super) fn tri_slopes(
    t: &[Vec3A; 3],
    o: Vec3A,
    (k, u, v): (usize, usize, usize),
    sk: f32,
) -> Option<[f32; 4]> {
    let a = t.map(|p| p - o);
    let b = a.map(|a| sk * a[k]);
    if !(b[0] > 0.0 && b[1] > 0.0 && b[2] > 0.0) {
        return None;
    }
    // One division for the three vertices (lane 3 repeats vertex 2).
    let inv = F32x4::splat(1.0) / F32x4::from_array([b[0], b[1], b[2], b[2]]);
    let tu = F32x4::from_array([a[0][u], a[1][u], a[2][u], a[2][u]]) * inv;
    let tv = F32x4::from_array([a[0][v], a[1][v], a[2][v], a[2][v]]) * inv;
    Some([tu.hmin(), tu.hmax(), tv.hmin(), tv.hmax()])
}

/// The groups (bit `gi`) whose slope rectangle meets the triangle's `ts` ([`tri_slopes`]):
/// first the rectangles of each four groups (`sub_rects`), then the groups of those that meet.
#[inline(always)]
pub(super) fn groups_meeting(sub_rects: &[SlopeRects], rects: &[SlopeRects], ts: &[f32; 4]) -> u64 {
    let ts = ts.map(F32x4::splat);
    let mut m = 0u64;
    for (q, sr) in sub_rects.iter().enumerate() {
        for j in bits(sr.meet(&ts) as u64) {
            let c = 4 * q + j;
            if let Some(r) = rects.get(c) {
                m |= (r.meet(&ts) as u64) << (4 * c);
            }
        }
    }
    m
}

impl PacketBuf {
    fn clear(&mut self) {
        self.groups.clear();
    }

    /// The group that takes the next ray.
    #[inline]
    fn open(&mut self) -> &mut Group {
        if self.groups.last().is_none_or(|g| g.len == 4) {
            self.groups.push(Group::empty());
        }
        let n = self.groups.len();
        &mut self.groups[n - 1]
    }

    fn seal(&mut self) {
        for g in &mut self.groups {
            g.seal();
        }
    }

    /// Writes every filled lane's result to `out` (out of line: inlined into the tile loop it
    /// cost 1 % more instructions, callgrind).
    #[inline(never)]
    fn write(&self, frame: &Frame, out: &mut [Option<Hit>]) {
        // Neighbouring hits are mostly on one mesh: the last mesh's span is kept.
        let (mut mesh, mut span) = (0, 0..0);
        for g in &self.groups {
            for i in 0..g.len as usize {
                out[g.slot[i] as usize] = g.result(i).map(|h| {
                    if !span.contains(&h.tri) {
                        (mesh, span) = frame.mesh_span(h.tri);
                    }
                    Hit { mesh, ..h }
                });
            }
        }
    }
}

/// Four frustum side planes through the common origin, one per lane: `n · (p − o) < 0` is
/// outside.
#[derive(Clone, Copy, Debug)]
pub(super) struct Planes {
    pub(super) o: Vec3A,
    pub(super) n: [F32x4; 3],
}

impl Planes {
    /// The side planes for dominant axis `k` (sign `sk`) and widened world slopes
    /// `[σu_min, σu_max, σv_min, σv_max]`: `a_U − σ_min·b ≥ 0`, `σ_max·b − a_U ≥ 0`, … with
    /// `b = s_K·a_K`. Per vertex and plane the sign of `n·a` equals that of
    /// `a_U − fl(σ·b)`, because `n` has one unit, one zero and one `∓σ·s_K` component.
    pub(super) fn new(o: Vec3A, k: usize, sk: f32, s: [f32; 4]) -> Self {
        let (u, v) = ((k + 1) % 3, (k + 2) % 3);
        let mut n = [[0.0f32; 4]; 3];
        n[u][0] = 1.0;
        n[k][0] = -s[0] * sk;
        n[u][1] = -1.0;
        n[k][1] = s[1] * sk;
        n[v][2] = 1.0;
        n[k][2] = -s[2] * sk;
        n[v][3] = -1.0;
        n[k][3] = s[3] * sk;
        Self {
            o,
            n: n.map(F32x4::from_array),
        }
    }

    /// Planes `p` is outside of.
    #[inline(always)]
    fn outside(&self, p: Vec3A) -> M32x4 {
        let a = p - self.o;
        let dot = self.n[0] * F32x4::splat(a.x)
            + self.n[1] * F32x4::splat(a.y)
            + self.n[2] * F32x4::splat(a.z);
        dot.cmplt(F32x4::splat(0.0))
    }

    /// True when all three vertices are outside one plane.
    #[inline(always)]
    pub(super) fn culls(&self, t: &[Vec3A; 3]) -> bool {
        (self.outside(t[0]) & self.outside(t[1]) & self.outside(t[2])).any()
    }
}

#[inline]
pub(super) fn widen_lo(s: f32) -> f32 {
    s - 1e-5 * (1.0 + s.abs())
}

#[inline]
pub(super) fn widen_hi(s: f32) -> f32 {
    s + 1e-5 * (1.0 + s.abs())
}

/// Traces a tile as `packet × packet` CGT packets.
pub(super) fn trace_tile(
    grid: &Grid,
    frame: &Frame,
    tile: &TileRays,
    packet: u32,
    out: &mut [Option<Hit>],
    s: &mut GridScratch,
) {
    let w = tile.width as usize;
    let h = tile.height() as usize;
    let p = packet.max(1) as usize;
    // A NaN range or a non-finite origin: no ray of the tile is valid.
    if !tile.origin.is_finite() || tile.t_max.is_nan() {
        out.fill(None);
        return;
    }
    let mut buf = std::mem::take(&mut s.packet);
    for y0 in (0..h).step_by(p) {
        for x0 in (0..w).step_by(p) {
            // Row-major over the block, four rays a group; the groups' storage is reused.
            let (ys, xs) = (y0..(y0 + p).min(h), x0..(x0 + p).min(w));
            buf.groups
                .resize_with((ys.len() * xs.len()).div_ceil(4), Group::empty);
            fill_block(&mut buf.groups, tile, ys, xs);
            run_packet(grid, frame, Some(tile.origin), &mut buf, s);
            buf.write(frame, out);
        }
    }
    // Rays beyond the last full row (dirs.len() not a multiple of width) go one by one.
    for (i, o) in out.iter_mut().enumerate().skip(w * h) {
        *o = intersect_dda(grid, frame, &tile.ray(i), s);
    }
    s.packet = buf;
}

/// Fills `groups` with the rays of the block `ys × xs` of `tile`, row-major, four rays a group.
fn fill_block(groups: &mut [Group], tile: &TileRays, ys: Range<usize>, xs: Range<usize>) {
    let w = tile.width as usize;
    if xs.len().is_multiple_of(4) {
        // Rows of whole groups (the usual block): four directions at a time, straight from the
        // row; the same groups as the lane-by-lane loop below.
        let mut gi = 0;
        for y in ys {
            let row = y * w + xs.start..y * w + xs.end;
            for (c, four) in tile.dirs[row.clone()].chunks_exact(4).enumerate() {
                let i = (row.start + 4 * c) as u32;
                if let (Ok(d), Some(g)) = (four.try_into(), groups.get_mut(gi)) {
                    g.set_dirs(tile.origin, d, 4, [i, i + 1, i + 2, i + 3], tile.t_max);
                }
                gi += 1;
            }
        }
        return;
    }
    let (mut d, mut slot, mut n, mut gi) = ([Vec3A::ZERO; 4], [0u32; 4], 0usize, 0usize);
    for y in ys {
        for x in xs.clone() {
            let i = y * w + x;
            (d[n], slot[n]) = (tile.dirs[i], i as u32);
            n += 1;
            if n == 4 {
                groups[gi].set_dirs(tile.origin, &d, n, slot, tile.t_max);
                (n, gi) = (0, gi + 1);
            }
        }
    }
    if n > 0 {
        groups[gi].set_dirs(tile.origin, &d, n, slot, tile.t_max);
    }
}

/// Traces up to four arbitrary rays as one packet (frustum culling only if they share an origin).
pub(super) fn trace_rays(
    grid: &Grid,
    frame: &Frame,
    rays: &[Ray],
    out: &mut [Option<Hit>],
    s: &mut GridScratch,
) {
    let mut buf = std::mem::take(&mut s.packet);
    buf.clear();
    for (i, r) in rays.iter().enumerate() {
        buf.open().push(r, i as u32);
    }
    buf.seal();
    let common = rays.windows(2).all(|w| w[0].origin == w[1].origin);
    let origin = rays.first().filter(|_| common).map(|r| r.origin);
    run_packet(grid, frame, origin, &mut buf, s);
    buf.write(frame, out);
    s.packet = buf;
}

/// The indices of the set bits of `m`, ascending.
#[inline(always)]
pub(super) fn bits(mut m: u64) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        (m != 0).then(|| {
            let i = m.trailing_zeros() as usize;
            m &= m - 1;
            i
        })
    })
}

/// The groups (bit `4i..4i+4` for sub-packet `i`) of the sub-packets whose frustum (`planes[i]`,
/// all through one origin) triangle `t` misses: `p − o` is broadcast once per vertex, not once
/// per sub-packet.
#[inline(always)]
pub(super) fn sub_culled_groups(planes: &[Planes], t: &[Vec3A; 3]) -> u64 {
    let Some(first) = planes.first() else {
        return 0;
    };
    let rel = t.map(|p| {
        let a = p - first.o;
        [F32x4::splat(a.x), F32x4::splat(a.y), F32x4::splat(a.z)]
    });
    let mut culled = 0u64;
    for (i, sp) in planes.iter().enumerate() {
        debug_assert_eq!(sp.o, first.o);
        let out = |a: &[F32x4; 3]| {
            (sp.n[0] * a[0] + sp.n[1] * a[1] + sp.n[2] * a[2]).cmplt(F32x4::splat(0.0))
        };
        if (out(&rel[0]) & out(&rel[1]) & out(&rel[2])).any() {
            culled |= 0xF << (4 * i);
        }
    }
    culled
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::procedural::Rng;

    /// A triangle's slope rectangle holds the slope (in f64) of every sampled point of it,
    /// vertices and edges included, for every walk axis and sign, at several scales and far from
    /// the origin; it is refused exactly when a vertex is not in front of the origin.
    #[test]
    fn triangle_slope_rectangle_holds_its_projection() {
        let mut rng = Rng::new(7);
        let mut held = 0;
        for n in 0..4000 {
            let scale = [1e-3f32, 1.0, 1e3][n % 3];
            let shift = if n % 5 == 0 { 1e5 } else { 0.0 };
            let p = |rng: &mut Rng| {
                Vec3A::new(
                    rng.range(-1.0, 1.0),
                    rng.range(-1.0, 1.0),
                    rng.range(-1.0, 1.0),
                ) * scale
                    + Vec3A::splat(shift)
            };
            let (o, t) = (p(&mut rng), [p(&mut rng), p(&mut rng), p(&mut rng)]);
            let k = n % 3;
            let sk = if n % 2 == 0 { 1.0f32 } else { -1.0 };
            let (u, v) = ((k + 1) % 3, (k + 2) % 3);
            let front = t.iter().all(|q| sk * (q[k] - o[k]) > 0.0);
            let Some(r) = tri_slopes(&t, o, (k, u, v), sk) else {
                assert!(!front, "refused a triangle in front");
                continue;
            };
            assert!(front, "accepted a triangle not in front");
            held += 1;
            let (od, td) = (o.as_dvec3(), t.map(|q| q.as_dvec3()));
            for s in 0..=20 {
                for w in 0..=20 - s {
                    let (bs, bw) = (s as f64 / 20.0, w as f64 / 20.0);
                    let q = td[0] * (1.0 - bs - bw) + td[1] * bs + td[2] * bw - od;
                    let b = sk as f64 * q[k];
                    let (su, sv) = (q[u] / b, q[v] / b);
                    let tol = |x: f64| 1e-6 * (1.0 + x.abs());
                    assert!(r[0] as f64 - tol(su) <= su && su <= r[1] as f64 + tol(su));
                    assert!(r[2] as f64 - tol(sv) <= sv && sv <= r[3] as f64 + tol(sv));
                }
            }
        }
        assert!(held > 200, "{held}");
    }

    /// A group's rectangle meets a triangle's exactly when the closed intervals overlap on both
    /// axes, lane by lane, touching included; empty lanes meet nothing; the two-level search
    /// finds the groups a flat search finds.
    #[test]
    fn slope_rectangles_meet_lane_by_lane() {
        let lanes = [
            [0.0, 1.0, 0.0, 1.0],
            [1.0, 2.0, 0.0, 1.0],
            [2.5, 3.0, 0.0, 1.0],
        ];
        let rects = SlopeRects::from_rects(&lanes);
        let b = |r: [f32; 4]| r.map(F32x4::splat);
        // Touches lane 1 at u = 2, overlaps lane 0, misses lane 2 (u) and the empty lane.
        assert_eq!(rects.meet(&b([0.5, 2.0, 0.5, 0.7])), 0b0011);
        // Misses every lane in v.
        assert_eq!(rects.meet(&b([0.0, 3.0, 1.5, 2.0])), 0);

        let mut rng = Rng::new(3);
        for _ in 0..2000 {
            let groups = 1 + rng.below(64) as usize;
            let mut r = |w: f32| {
                let (u, v) = (rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
                [u, u + w * rng.f32(), v, v + w * rng.f32()]
            };
            let g: Vec<[f32; 4]> = (0..groups).map(|_| r(0.3)).collect();
            let ts = r(0.5);
            let rects: Vec<SlopeRects> = g.chunks(4).map(SlopeRects::from_rects).collect();
            let subs: Vec<[f32; 4]> = g.chunks(4).map(rect_union).collect();
            let sub_rects: Vec<SlopeRects> = subs.chunks(4).map(SlopeRects::from_rects).collect();
            let want = g.iter().enumerate().fold(0u64, |m, (i, r)| {
                let meets = r[1] >= ts[0] && r[0] <= ts[1] && r[3] >= ts[2] && r[2] <= ts[3];
                m | (meets as u64) << i
            });
            assert_eq!(groups_meeting(&sub_rects, &rects, &ts), want);
        }
    }
}
