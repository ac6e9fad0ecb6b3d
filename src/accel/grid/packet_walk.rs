//! One packet of the coherent grid traversal (Wald, Ize, Kensler, Knoll, Parker, "Ray Tracing
//! Animated Scenes using Coherent Grid Traversal", SIGGRAPH 2006), phase by phase. The formulas
//! are those of `frustum.rs`'s module docs: in grid coordinates, over `ζ ∈ [ζ_a, ζ_b]` the packet
//! covers `u ∈ [min a + min(δ_a·σ_min, δ_b·σ_min), max a + max(δ_a·σ_max, δ_b·σ_max)]`
//! (`δ = ζ − ζ_ref`), likewise in `v`.
//!
//! 1. [`dominant_axis`]: the walk axis `K`, on which every valid ray has one sign (none: every
//!    ray by the 3D-DDA, [`trace_per_ray`]);
//! 2. [`bound_slopes`]: the widened slope rectangles `σu ∈ [σu_min, σu_max]`,
//!    `σv ∈ [σv_min, σv_max]` of each group, each sub-packet of four groups and the packet;
//! 3. [`Footprint::new`]: the offsets `a_r` at `ζ_ref`, the `δ` range in which the packet's
//!    rectangle overlaps the grid, and the slices walked;
//! 4. [`set_up_lanes`]: live lanes, and the last slice each lane's `t_max` allows;
//! 5. the packet's frustum side planes, and its sub-packets' ([`sub_planes`]);
//! 6. [`walk_slices`]: per slice, [`retire`] the lanes past their last slice, cut the packet's
//!    rectangle to the slice's occupancy ([`Footprint::slice_cells`]), and per cell and
//!    triangle: the mailbox, the frustum ([`Cull::meets`]), the ray tests ([`test_triangle`]).
//!
//! **Retirement**: a ray that found a hit at `t` needs no slice beyond the one holding
//! `ζ(t) + m` (`m` = [`CELL_EPS`] plus `10⁻⁵` of the distance, far above the kernel's rounding):
//! a closer triangle is hit at a point inside a cell of an earlier or the same slice, and every
//! triangle is listed in every cell its (widened) box touches. A packet ends when all its rays
//! have retired.

use super::frustum::{
    bits, groups_meeting, rect_union, sub_culled_groups, tri_slopes, widen_hi, widen_lo, Group,
    PacketBuf, Planes, SlopeRects,
};
use super::traverse::intersect_dda;
use super::{cell_floor, Grid, GridScratch, Layout, OccRect, CELL_EPS};
use crate::scene::hit_filter::keep_lanes;
use crate::scene::Frame;
use crate::simd::{
    intersect_tri4, intersect_tri4_permuted, intersect_tri4_shared, F32x4, M32x4, PermutedTri,
    SharedTri,
};
use glam::Vec3A;

/// Traces the rays of `buf` as one packet; results land in the groups' hit fields.
/// `origin`: the rays' common origin, when they share one.
pub(super) fn run_packet(
    grid: &Grid,
    frame: &Frame,
    origin: Option<Vec3A>,
    buf: &mut PacketBuf,
    s: &mut GridScratch,
) {
    if grid.is_empty() || buf.groups.iter().all(|g| g.active == 0) {
        return;
    }
    let Some((k, skf)) = dominant_axis(&buf.groups) else {
        crate::count!(s, fallbacks += 1);
        trace_per_ray(grid, frame, &mut buf.groups, s);
        return;
    };
    let ws = bound_slopes(buf, k, s);
    let Some(fp) = Footprint::new(&grid.layout, (k, skf), ws, origin, &buf.groups) else {
        return;
    };
    set_up_lanes(&mut buf.groups, &fp, origin, &grid.layout);
    let planes = origin
        .filter(|_| grid.config.frustum_cull)
        .map(|o| Planes::new(o, k, skf, ws));
    sub_planes(buf, planes.as_ref(), k, skf);
    walk_slices(grid, frame, &fp, planes, origin.is_some(), buf, s);
}

/// The dominant axis of the packet: an axis on which every valid ray has the same non-zero sign,
/// preferring the largest `|d|` of the first valid ray; `None` when no axis qualifies.
fn dominant_axis(groups: &[Group]) -> Option<(usize, f32)> {
    let mut pos = [true; 3];
    let mut neg = [true; 3];
    let mut first: Option<[f32; 3]> = None;
    for g in groups.iter().filter(|g| g.active != 0) {
        for a in 0..3 {
            let d = F32x4::from_array(g.d[a]);
            pos[a] &= d.cmpgt(F32x4::splat(0.0)).bitmask() & g.active == g.active;
            neg[a] &= d.cmplt(F32x4::splat(0.0)).bitmask() & g.active == g.active;
        }
        if first.is_none() {
            let i = g.active.trailing_zeros() as usize;
            first = Some([g.d[0][i], g.d[1][i], g.d[2][i]]);
        }
    }
    let d0 = first?;
    let mut best: Option<(usize, f32)> = None;
    for a in 0..3 {
        if (pos[a] || neg[a]) && best.is_none_or(|(b, _)| d0[a].abs() > d0[b].abs()) {
            best = Some((a, if pos[a] { 1.0 } else { -1.0 }));
        }
    }
    best
}

/// Every valid ray of the packet by the 3D-DDA (a packet without a common sign on any axis).
fn trace_per_ray(grid: &Grid, frame: &Frame, groups: &mut [Group], s: &mut GridScratch) {
    for g in groups.iter_mut() {
        for i in 0..4 {
            if g.active >> i & 1 == 0 {
                continue;
            }
            if let Some(h) = intersect_dda(grid, frame, &g.ray(i), s) {
                g.hit |= 1 << i;
                (g.t[i], g.tri[i], g.u[i], g.v[i]) = (h.t, h.tri, h.u, h.v);
            }
        }
    }
}

/// The world slopes `d_U/|d_K|`, `d_V/|d_K|` of the valid lanes, bounded lane-parallel and
/// widened: per group (`buf.rects`, four groups a [`SlopeRects`]), per sub-packet of four
/// groups (`buf.sub`, and `buf.sub_rects`, sixteen groups a [`SlopeRects`]); returns the
/// packet's `[σu_min, σu_max, σv_min, σv_max]`.
fn bound_slopes(buf: &mut PacketBuf, k: usize, s: &mut GridScratch) -> [f32; 4] {
    let (u, v) = ((k + 1) % 3, (k + 2) % 3);
    buf.sub.clear();
    buf.rects.clear();
    for four in buf.groups.chunks(4) {
        let mut r = [[
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::INFINITY,
            f32::NEG_INFINITY,
        ]; 4];
        for (g, r) in four.iter().zip(r.iter_mut()).filter(|(g, _)| g.active != 0) {
            crate::count!(s, rays += g.active.count_ones());
            let act = M32x4::from_bits(g.active);
            let inv = F32x4::splat(1.0) / F32x4::from_array(g.d[k]).abs();
            let wu = F32x4::from_array(g.d[u]) * inv;
            let wv = F32x4::from_array(g.d[v]) * inv;
            let (pinf, ninf) = (F32x4::splat(f32::INFINITY), F32x4::splat(f32::NEG_INFINITY));
            *r = [
                widen_lo(F32x4::select(act, wu, pinf).hmin()),
                widen_hi(F32x4::select(act, wu, ninf).hmax()),
                widen_lo(F32x4::select(act, wv, pinf).hmin()),
                widen_hi(F32x4::select(act, wv, ninf).hmax()),
            ];
        }
        let rects = SlopeRects::from_rects(&r);
        buf.sub.push([
            rects.lo_u.hmin(),
            rects.hi_u.hmax(),
            rects.lo_v.hmin(),
            rects.hi_v.hmax(),
        ]);
        buf.rects.push(rects);
    }
    buf.sub_rects.clear();
    for sixteen in buf.sub.chunks(4) {
        buf.sub_rects.push(SlopeRects::from_rects(sixteen));
    }
    rect_union(&buf.sub)
}

/// Where a packet lies in grid space: its rays' offsets and slopes, and the slices it walks.
#[derive(Clone, Copy, Debug)]
struct Footprint {
    /// The walk axis `K` and the other two, `U = (K + 1) % 3`, `V = (K + 2) % 3`.
    axes: (usize, usize, usize),
    /// The rays' common sign of `d_K`.
    skf: f32,
    /// Grid-space slope bounds `σ^g = σ · inv_cell_U / inv_cell_K` in `U` and in `V`.
    su: (f64, f64),
    sv: (f64, f64),
    /// `ζ` of the rearmost origin, and the range of the rays' offsets `a_r` there.
    zeta_ref: f64,
    au: (f64, f64),
    av: (f64, f64),
    /// The `δ` range in which the packet's rectangle overlaps the grid.
    d_lo: f64,
    d_hi: f64,
    /// The grid's resolution in `U` and `V`.
    ru: f64,
    rv: f64,
    walk: Walk,
}

impl Footprint {
    /// The footprint of the packet `groups` walking axis `k` with sign `skf`, of widened world
    /// slopes `ws` ([`bound_slopes`]); `None` when its rectangle never overlaps the grid. The
    /// `ζ` range is the part of the grid's `K` extent where both rectangles overlap the grid
    /// (each bound is linear in `δ`), so a packet that misses the grid costs only its set-up.
    fn new(
        l: &Layout,
        (k, skf): (usize, f32),
        ws: [f32; 4],
        origin: Option<Vec3A>,
        groups: &[Group],
    ) -> Option<Self> {
        let (u, v) = ((k + 1) % 3, (k + 2) % 3);
        let sk = skf as f64;
        let (ru_k, rv_k) = (l.inv_cell[u] / l.inv_cell[k], l.inv_cell[v] / l.inv_cell[k]);
        let su = (ws[0] as f64 * ru_k, ws[1] as f64 * ru_k);
        let sv = (ws[2] as f64 * rv_k, ws[3] as f64 * rv_k);
        let (zeta_ref, au, av) = match origin {
            Some(o) => {
                let g = l.grid_point(o.as_dvec3());
                (sk * g[k], (g[u], g[u]), (g[v], g[v]))
            }
            None => offsets(l, (k, u, v), sk, groups),
        };
        let (ru, rv, rk) = (l.res[u] as f64, l.res[v] as f64, l.res[k] as f64);
        let (zl, zh) = if sk > 0.0 { (0.0, rk) } else { (-rk, 0.0) };
        let (mut d_lo, mut d_hi) = ((zl - zeta_ref).max(0.0), zh - zeta_ref);
        (d_lo, d_hi) = clip_linear(d_lo, d_hi, au.1, su.1, -CELL_EPS, true);
        (d_lo, d_hi) = clip_linear(d_lo, d_hi, au.0, su.0, ru + CELL_EPS, false);
        (d_lo, d_hi) = clip_linear(d_lo, d_hi, av.1, sv.1, -CELL_EPS, true);
        (d_lo, d_hi) = clip_linear(d_lo, d_hi, av.0, sv.0, rv + CELL_EPS, false);
        let (d_lo, d_hi) = ((d_lo - CELL_EPS).max(0.0), d_hi + CELL_EPS);
        // NaN-safe: a NaN bound also ends the packet.
        if d_lo.partial_cmp(&d_hi).is_none_or(|o| o.is_gt()) {
            return None;
        }
        let top = rk - 1.0;
        let k_first = cell_floor(sk * (zeta_ref + d_lo), top) as i64;
        let k_last = cell_floor(sk * (zeta_ref + d_hi), top) as i64;
        let step: i64 = if sk > 0.0 { 1 } else { -1 };
        let walk = Walk {
            sk,
            k_first,
            step,
            top,
            n_end: ((k_last - k_first) * step) as i32,
            ic_k: l.inv_cell[k],
        };
        Some(Self {
            axes: (k, u, v),
            skf,
            su,
            sv,
            zeta_ref,
            au,
            av,
            d_lo,
            d_hi,
            ru,
            rv,
            walk,
        })
    }

    /// The cells `i0..=i1` (in `U`) × `j0..=j1` (in `V`) of slice `slab` that the packet's
    /// rectangle covers, cut to the slice's occupancy rectangle (`occ_k[slab]`); `None` when
    /// that leaves none. Each bound is one multiply-add from `ζ_ref` (direct evaluation, so
    /// rounding never accumulates), widened by [`CELL_EPS`].
    #[inline(always)]
    fn slice_cells(&self, slab: i64, occ_k: &[OccRect]) -> Option<(usize, usize, usize, usize)> {
        let (au, av, su, sv) = (self.au, self.av, self.su, self.sv);
        // Planes of the slab in ζ, near then far, as δ from ζ_ref.
        let (z_near, z_far) = if self.walk.sk > 0.0 {
            (slab as f64, slab as f64 + 1.0)
        } else {
            (slab as f64 + 1.0, slab as f64)
        };
        let sk = self.walk.sk;
        let da = (sk * z_near - self.zeta_ref).max(self.d_lo);
        let db = (sk * z_far - self.zeta_ref).min(self.d_hi).max(da);
        let ulo = au.0 + (da * su.0).min(db * su.0) - CELL_EPS;
        let uhi = au.1 + (da * su.1).max(db * su.1) + CELL_EPS;
        let vlo = av.0 + (da * sv.0).min(db * sv.0) - CELL_EPS;
        let vhi = av.1 + (da * sv.1).max(db * sv.1) + CELL_EPS;
        let (ru, rv) = (self.ru, self.rv);
        if !(uhi >= 0.0 && ulo < ru && vhi >= 0.0 && vlo < rv) {
            return None;
        }
        // The packet's rectangle, cut to the slice's non-empty cells (none: skip the slice).
        let occ = occ_k[slab as usize];
        let i0 = (cell_floor(ulo, ru - 1.0) as usize).max(occ[0] as usize);
        let i1 = (cell_floor(uhi, ru - 1.0) as usize).min(occ[1] as usize);
        let j0 = (cell_floor(vlo, rv - 1.0) as usize).max(occ[2] as usize);
        let j1 = (cell_floor(vhi, rv - 1.0) as usize).min(occ[3] as usize);
        if i0 > i1 || j0 > j1 {
            return None;
        }
        Some((i0, i1, j0, j1))
    }
}

/// Rays without a common origin: `ζ_ref` = the rearmost origin's `ζ`, and the ranges of the
/// rays' `u` and `v` offsets, each ray followed back (or forward) to `ζ_ref`.
fn offsets(
    l: &Layout,
    (k, u, v): (usize, usize, usize),
    sk: f64,
    groups: &[Group],
) -> (f64, (f64, f64), (f64, f64)) {
    let mut zr = f64::INFINITY;
    for g in groups {
        for i in (0..4).filter(|&i| g.active >> i & 1 != 0) {
            zr = zr.min(zeta_of(l, k, sk, g.ray(i).origin));
        }
    }
    let (mut au, mut av) = (
        (f64::INFINITY, f64::NEG_INFINITY),
        (f64::INFINITY, f64::NEG_INFINITY),
    );
    for g in groups {
        for i in (0..4).filter(|&i| g.active >> i & 1 != 0) {
            let r = g.ray(i);
            let og = l.grid_point(r.origin.as_dvec3());
            let d = r.dir.as_dvec3() * l.inv_cell;
            let back = zr - sk * og[k];
            let (a_u, a_v) = (
                og[u] + back * d[u] / d[k].abs(),
                og[v] + back * d[v] / d[k].abs(),
            );
            au = (au.0.min(a_u), au.1.max(a_u));
            av = (av.0.min(a_v), av.1.max(a_v));
        }
    }
    (zr, au, av)
}

/// Makes every valid lane live, with the last slice its finite `t_max` allows.
fn set_up_lanes(groups: &mut [Group], fp: &Footprint, origin: Option<Vec3A>, l: &Layout) {
    let (k, _, _) = fp.axes;
    for g in groups.iter_mut() {
        g.live = g.active;
        g.last = [fp.walk.n_end; 4];
        for i in 0..4 {
            if g.active >> i & 1 != 0 && g.t_end[i].is_finite() {
                let zo = match origin {
                    Some(_) => fp.zeta_ref,
                    None => zeta_of(l, k, fp.walk.sk, g.ray(i).origin),
                };
                g.last[i] = fp.walk.last_for_hit(zo, g.d[k][i], g.t_end[i].max(0.0));
            }
        }
        g.retire_at = min_live(&g.last, g.live);
    }
}

/// Packets of more than four groups cull each triangle that passes the packet's frustum
/// (`planes`) against each sub-packet's frustum too (the same plane test on fewer rays): fills
/// `buf.sub_planes` from the sub-packets' slopes.
fn sub_planes(buf: &mut PacketBuf, planes: Option<&Planes>, k: usize, skf: f32) {
    buf.sub_planes.clear();
    if let (Some(p), true) = (planes, buf.groups.len() > 4) {
        for &sw in &buf.sub {
            buf.sub_planes.push(Planes::new(p.o, k, skf, sw));
        }
    }
}

/// The frustum culling of one packet: its side planes (none without a common origin or with
/// culling off), its sub-packets' planes and the slope rectangles of its groups.
struct Cull<'a> {
    planes: Option<Planes>,
    sub_planes: &'a [Planes],
    rects: &'a [SlopeRects],
    sub_rects: &'a [SlopeRects],
    axes: (usize, usize, usize),
    skf: f32,
}

impl Cull<'_> {
    /// The groups of `live` whose frustum triangle `t` meets (0: culled): the packet's planes
    /// first, then per group by slope rectangles when the vertices lie in front of the origin,
    /// else per sub-packet by planes.
    #[inline(always)]
    fn meets(&self, t: &[Vec3A; 3], live: u64) -> u64 {
        let Some(p) = &self.planes else {
            return live;
        };
        if p.culls(t) {
            return 0;
        }
        let meet = match tri_slopes(t, p.o, self.axes, self.skf) {
            Some(ts) => groups_meeting(self.sub_rects, self.rects, &ts),
            None => !sub_culled_groups(self.sub_planes, t),
        };
        live & meet
    }
}

/// What the ray tests of one packet share across triangles.
struct TriTests<'a> {
    /// Set at the first triangle that survives culling: the groups' watertight set-up, and the
    /// one axis permutation of the whole packet if it has one (the usual case for coherent
    /// rays: each triangle is then permuted once, not once per group).
    perm: Option<Option<(usize, usize, usize)>>,
    /// The rays share an origin, and `ζ_ref` then.
    common: bool,
    zeta_common: Option<f64>,
    walk: Walk,
    layout: &'a Layout,
    k: usize,
}

/// Walks the packet's slices (its groups set up by [`set_up_lanes`]), testing the triangles of
/// every cell of each slice's rectangle against the groups whose frustum they meet.
fn walk_slices(
    grid: &Grid,
    frame: &Frame,
    fp: &Footprint,
    planes: Option<Planes>,
    common: bool,
    buf: &mut PacketBuf,
    s: &mut GridScratch,
) {
    let stamp = s.next_stamp(frame.len());
    let l = &grid.layout;
    let (k, u, v) = fp.axes;
    let (stride_k, stride_u, stride_v) = (l.stride[k], l.stride[u], l.stride[v]);
    let occ_k = &grid.occ[k][..];
    let PacketBuf {
        groups,
        sub_planes,
        rects,
        sub_rects,
        ..
    } = buf;
    let cull = Cull {
        planes,
        sub_planes,
        rects,
        sub_rects,
        axes: fp.axes,
        skf: fp.skf,
    };
    // Bit `gi`: group `gi` has live lanes (at most 64 groups: 16×16 rays).
    debug_assert!(groups.len() <= 64);
    let mut live = 0u64;
    let mut retire_min = i32::MAX;
    for (gi, g) in groups.iter().enumerate() {
        if g.live != 0 {
            live |= 1 << gi;
            retire_min = retire_min.min(g.retire_at);
        }
    }
    let mut tests = TriTests {
        perm: None,
        common,
        zeta_common: common.then_some(fp.zeta_ref),
        walk: fp.walk,
        layout: l,
        k,
    };
    for n in 0..=fp.walk.n_end {
        // Retire lanes whose last slice has passed (only when some group's has).
        if n > retire_min {
            retire_min = retire(groups, &mut live, n);
            if live == 0 {
                break;
            }
        }
        crate::count!(s, steps += 1);
        let slab = fp.walk.k_first + n as i64 * fp.walk.step;
        let Some((i0, i1, j0, j1)) = fp.slice_cells(slab, occ_k) else {
            continue;
        };
        let base = slab as usize * stride_k;
        for j in j0..=j1 {
            for i in i0..=i1 {
                crate::count!(s, cells += 1);
                let idx = base + j * stride_v + i * stride_u;
                for &tri in grid.cell_tris(idx) {
                    let mb = &mut s.mailbox[tri as usize];
                    if *mb == stamp && grid.config.mailbox {
                        crate::count!(s, mailbox_hits += 1);
                        continue;
                    }
                    *mb = stamp;
                    let t = frame.tri(tri);
                    let meet = cull.meets(&t, live);
                    if meet == 0 {
                        crate::count!(s, culled += 1);
                        continue;
                    }
                    test_triangle(&mut tests, groups, meet, frame, tri, t, &mut retire_min, s);
                }
            }
        }
    }
}

/// Retires, at slice `n`, the live lanes whose last slice has passed (their `t_max` becomes
/// `-∞`) and the groups left without live lanes (their bit in `live`); returns the smallest
/// retirement slice left.
#[inline]
fn retire(groups: &mut [Group], live: &mut u64, n: i32) -> i32 {
    let mut retire_min = i32::MAX;
    for gi in bits(*live) {
        let g = &mut groups[gi];
        if n > g.retire_at {
            let mut tm = g.t_max.to_array();
            for (i, t) in tm.iter_mut().enumerate() {
                if g.live >> i & 1 != 0 && n > g.last[i] {
                    g.live &= !(1 << i);
                    *t = f32::NEG_INFINITY;
                }
            }
            g.t_max = F32x4::from_array(tm);
            g.retire_at = min_live(&g.last, g.live);
        }
        retire_min = retire_min.min(g.retire_at);
        if g.live == 0 {
            *live &= !(1 << gi);
        }
    }
    retire_min
}

/// Tests triangle `tri` (vertices `t`) against the live rays of the groups in `meet`, four at a
/// time, and records the hits the surface filter keeps; a group that got one lowers
/// `retire_min` to its retirement slice.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn test_triangle(
    tests: &mut TriTests,
    groups: &mut [Group],
    meet: u64,
    frame: &Frame,
    tri: u32,
    t: [Vec3A; 3],
    retire_min: &mut i32,
    s: &mut GridScratch,
) {
    // Variants of this loop that did not pay: docs/experiments.md#cgt-triangle-loop.
    let perm = *tests.perm.get_or_insert_with(|| prepare(groups));
    let pt = perm.map(|q| PermutedTri::new(&t, q));
    let mut shared: Option<SharedTri> = None;
    for gi in bits(meet) {
        let g = &mut groups[gi];
        crate::count!(s, tri_tests += g.live.count_ones());
        let (ok, th, tu, tv) = match (&pt, tests.common) {
            // One origin and permutation for the packet: the triangle is taken relative to
            // the origin once, by the first group that tests it.
            (Some(pt), true) => {
                let st = shared.get_or_insert_with(|| SharedTri::new(&g.pre, pt));
                intersect_tri4_shared(&g.pre, st, g.t_max)
            }
            (Some(pt), false) => intersect_tri4_permuted(&g.pre, pt, g.t_max),
            (None, _) => intersect_tri4(&g.pre, t[0], t[1], t[2], g.t_max),
        };
        let mut m = ok.bitmask() & g.live;
        if m != 0 {
            m = keep_lanes(frame, tri, t, m, |i| {
                let r = g.ray(i);
                (r.origin, r.dir)
            });
        }
        if m != 0 {
            let (walk, zc) = (&tests.walk, tests.zeta_common);
            record_hits(g, m, tri, th, tu, tv, walk, zc, tests.layout, tests.k);
            *retire_min = (*retire_min).min(g.retire_at);
        }
    }
}

/// Clips `[lo, hi]` to the `δ` where `a + δ·s ≥ c` (`ge`) or `a + δ·s ≤ c`.
#[inline]
fn clip_linear(lo: f64, hi: f64, a: f64, s: f64, c: f64, ge: bool) -> (f64, f64) {
    if s == 0.0 {
        let ok = if ge { a >= c } else { a <= c };
        return if ok {
            (lo, hi)
        } else {
            (f64::INFINITY, f64::NEG_INFINITY)
        };
    }
    let x = (c - a) / s;
    // Solutions lie above `x` when the bound grows towards the feasible side.
    if (s > 0.0) == ge {
        (lo.max(x), hi)
    } else {
        (lo, hi.min(x))
    }
}

/// The walk of one packet along `k`: its slices and how a `ζ` maps to one.
#[derive(Clone, Copy, Debug)]
struct Walk {
    sk: f64,
    k_first: i64,
    step: i64,
    top: f64,
    n_end: i32,
    /// Grid cells per world unit along `K` (`inv_cell[k]`).
    ic_k: f64,
}

impl Walk {
    /// The slice (walk order) holding `ζ`, clamped to `0..=n_end`.
    #[inline]
    fn slice_of(&self, zeta: f64) -> i32 {
        let slab = cell_floor(self.sk * zeta, self.top) as i64;
        (((slab - self.k_first) * self.step).clamp(0, self.n_end as i64)) as i32
    }

    /// The last slice a ray from `ζ_o` with `|d_K| = dk` needs once it has a hit at `t`.
    #[inline]
    fn last_for_hit(&self, zeta_o: f64, dk: f32, t: f32) -> i32 {
        let dist = t as f64 * (dk.abs() as f64 * self.ic_k);
        self.slice_of(zeta_o + dist + CELL_EPS + 1e-5 * dist.abs())
    }
}

/// Grid-space `ζ` of a world point.
#[inline]
fn zeta_of(l: &Layout, k: usize, sk: f64, p: Vec3A) -> f64 {
    sk * (p[k] as f64 - l.origin[k]) * l.inv_cell[k]
}

/// Sets up every group ([`Group::prepare`]) and returns the permutation all valid lanes share.
#[cold]
fn prepare(groups: &mut [Group]) -> Option<(usize, usize, usize)> {
    for g in groups.iter_mut() {
        g.prepare();
    }
    let mut perms = groups
        .iter()
        .filter(|g| g.active != 0)
        .map(|g| g.pre.permutation());
    let first = perms.next().flatten();
    first.filter(|&q| perms.all(|p| p == Some(q)))
}

/// `min(last[i])` over the lanes of `live` (`i32::MAX` when none).
#[inline]
fn min_live(last: &[i32; 4], live: u32) -> i32 {
    (0..4)
        .filter(|&i| live >> i & 1 != 0)
        .map(|i| last[i])
        .min()
        .unwrap_or(i32::MAX)
}

/// Keeps the lanes of `m` whose hit beats the lane's best (tie rule
/// [`Hit::closer_than`](crate::math::Hit::closer_than)), and moves their retirement slice
/// forward.
#[cold]
#[allow(clippy::too_many_arguments)]
fn record_hits(
    g: &mut Group,
    mut m: u32,
    tri: u32,
    th: F32x4,
    tu: F32x4,
    tv: F32x4,
    walk: &Walk,
    zeta_common: Option<f64>,
    l: &Layout,
    k: usize,
) {
    let (th, tu, tv) = (th.to_array(), tu.to_array(), tv.to_array());
    let mut tm = g.t_max.to_array();
    while m != 0 {
        let i = m.trailing_zeros() as usize;
        m &= m - 1;
        let had = g.hit >> i & 1 != 0;
        if had && !(th[i] < g.t[i] || (th[i] == g.t[i] && tri < g.tri[i])) {
            continue;
        }
        g.hit |= 1 << i;
        (g.t[i], g.tri[i], g.u[i], g.v[i]) = (th[i], tri, tu[i], tv[i]);
        tm[i] = th[i];
        let zo = zeta_common.unwrap_or_else(|| zeta_of(l, k, walk.sk, g.ray(i).origin));
        g.last[i] = g.last[i].min(walk.last_for_hit(zo, g.d[k][i], th[i]));
    }
    g.t_max = F32x4::from_array(tm);
    g.retire_at = min_live(&g.last, g.live);
}
