//! Coherent grid traversal (Wald, Ize, Kensler, Knoll, Parker, "Ray Tracing Animated Scenes using
//! Coherent Grid Traversal", SIGGRAPH 2006): a packet walks the grid slice by slice along its
//! dominant axis `K`, visiting every cell of the rectangle its frustum covers in the slice.
//!
//! In grid coordinates with `ζ = s_K·z` (`s_K` the common sign of the rays' `d_K`), ray `r` is at
//! `u_r(ζ) = a_r + (ζ − ζ_ref)·σ_r` with slope `σ_r = d_U / |d_K|`, so over `ζ ∈ [ζ_a, ζ_b]` the
//! packet covers `u ∈ [min a + min(δ_a·σ_min, δ_b·σ_min), max a + max(δ_a·σ_max, δ_b·σ_max)]`
//! (`δ = ζ − ζ_ref ≥ 0`), exact for a common origin, conservative otherwise; likewise for `V`.
//! The four scalars per axis are set up once per packet; each slice costs one multiply-add per
//! bound (direct evaluation rather than the paper's running sum, so rounding never accumulates).
//!
//! Frustum culling (common origin only): the four side planes `a_U ≥ σ_min·b`, `a_U ≤ σ_max·b`,
//! and the same in `V`, where `a = p − o` and `b = s_K·(p_K − o_K)`, with slopes widened by
//! `1e-5·(1 + |σ|)` to cover f32 rounding; a triangle is culled when its three vertices are out of
//! the same plane. Each surviving triangle is tested against the packet's live rays four at a time
//! ([`intersect_tri4`], lane by lane equal to the scalar kernel). Mailboxing: one stamp per packet. Ray `r` retires at the slice whose near plane
//! lies beyond its hit (`t_hit < t_near,r`): a triangle first met in slice `k` can only be hit in
//! slabs `≥ k`. Packets whose rays have no common sign on any axis fall back to per-ray DDA.

use super::traverse::{clip_to_grid, intersect_dda};
use super::{cell_floor, Grid, GridScratch, CELL_EPS};
use crate::accel::TileRays;
use crate::math::{Hit, Ray};
use crate::scene::Frame;
use crate::simd::{intersect_tri4, F32x4, Ray4, RayPre4};
use glam::{DVec3, Vec3A};

/// One ray of a packet.
#[derive(Clone, Copy, Debug)]
struct PRay {
    ray: Ray,
    /// Grid-space origin.
    o: DVec3,
    /// `1 / d_K` in grid space.
    inv_dk: f64,
    /// Grid exit distance (`-inf` when the ray misses the grid).
    t_exit: f64,
    best: Option<Hit>,
    /// Where the result goes.
    slot: u32,
}

/// Four rays of a packet tested together with the 4-wide watertight kernel.
#[derive(Clone, Copy, Debug)]
struct Group {
    pre: RayPre4,
    /// Per-lane upper bound: the ray's `t_max`, then its best hit's `t`; `-inf` once retired
    /// (and in filler lanes).
    t_max: F32x4,
    /// Indices into the packet's rays (filler lanes repeat the last one and are inactive).
    idx: [u16; 4],
    /// Lanes not yet retired.
    live: u32,
}

/// Reused packet buffers (in the thread's scratch).
#[derive(Clone, Debug, Default)]
pub(crate) struct PacketBuf {
    rays: Vec<PRay>,
    live: Vec<u16>,
    groups: Vec<Group>,
}

/// Four frustum side planes in world space, relative to the common origin.
#[derive(Clone, Copy, Debug)]
struct Planes {
    o: Vec3A,
    k: usize,
    u: usize,
    v: usize,
    sk: f32,
    /// `[σu_min, σu_max, σv_min, σv_max]`, widened.
    s: [f32; 4],
}

impl Planes {
    /// Bit `i` set when `p` is outside plane `i`.
    #[inline]
    fn outside(&self, p: Vec3A) -> u32 {
        let a = p - self.o;
        let b = self.sk * a[self.k];
        let (au, av) = (a[self.u], a[self.v]);
        (au < self.s[0] * b) as u32
            | ((au > self.s[1] * b) as u32) << 1
            | ((av < self.s[2] * b) as u32) << 2
            | ((av > self.s[3] * b) as u32) << 3
    }

    #[inline]
    fn culls(&self, t: [Vec3A; 3]) -> bool {
        self.outside(t[0]) & self.outside(t[1]) & self.outside(t[2]) != 0
    }
}

#[inline]
fn widen_lo(s: f32) -> f32 {
    s - 1e-5 * (1.0 + s.abs())
}

#[inline]
fn widen_hi(s: f32) -> f32 {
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
    let mut buf = std::mem::take(&mut s.packet);
    for y0 in (0..h).step_by(p) {
        for x0 in (0..w).step_by(p) {
            buf.rays.clear();
            for y in y0..(y0 + p).min(h) {
                for x in x0..(x0 + p).min(w) {
                    let i = y * w + x;
                    out[i] = None;
                    push_ray(&mut buf, tile.ray(i), i as u32);
                }
            }
            run_packet(grid, frame, true, &mut buf, s);
            for r in &buf.rays {
                out[r.slot as usize] = r.best;
            }
        }
    }
    // Rays beyond the last full row (dirs.len() not a multiple of width) go one by one.
    for (i, o) in out.iter_mut().enumerate().skip(w * h) {
        *o = intersect_dda(grid, frame, &tile.ray(i), s);
    }
    s.packet = buf;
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
    buf.rays.clear();
    for (i, r) in rays.iter().enumerate() {
        out[i] = None;
        push_ray(&mut buf, *r, i as u32);
    }
    let common = buf
        .rays
        .windows(2)
        .all(|w| w[0].ray.origin == w[1].ray.origin);
    run_packet(grid, frame, common, &mut buf, s);
    for r in &buf.rays {
        out[r.slot as usize] = r.best;
    }
    s.packet = buf;
}

#[inline]
fn push_ray(buf: &mut PacketBuf, ray: Ray, slot: u32) {
    if ray.is_valid() {
        buf.rays.push(PRay {
            ray,
            o: DVec3::ZERO,
            inv_dk: 0.0,
            t_exit: f64::NEG_INFINITY,
            best: None,
            slot,
        });
    }
}

/// The dominant axis of the packet: an axis on which every ray has the same non-zero sign,
/// preferring the largest `|d|` of the first ray; `None` when no axis qualifies.
fn dominant_axis(rays: &[PRay]) -> Option<(usize, f64)> {
    let d0 = rays.first()?.ray.dir;
    let mut best: Option<(usize, f64)> = None;
    for a in 0..3 {
        let pos = rays.iter().all(|r| r.ray.dir[a] > 0.0);
        let neg = rays.iter().all(|r| r.ray.dir[a] < 0.0);
        if (pos || neg) && best.is_none_or(|(b, _)| d0[a].abs() > d0[b].abs()) {
            best = Some((a, if pos { 1.0 } else { -1.0 }));
        }
    }
    best
}

/// Traces the rays of `buf` as one packet; results land in `buf.rays[..].best`.
fn run_packet(grid: &Grid, frame: &Frame, common: bool, buf: &mut PacketBuf, s: &mut GridScratch) {
    if buf.rays.is_empty() || grid.is_empty() {
        return;
    }
    let Some((k, sk)) = dominant_axis(&buf.rays) else {
        crate::count!(s, fallbacks += 1);
        for r in buf.rays.iter_mut() {
            r.best = intersect_dda(grid, frame, &r.ray, s);
        }
        return;
    };
    crate::count!(s, rays += buf.rays.len());
    let l = &grid.layout;
    let (u, v) = ((k + 1) % 3, (k + 2) % 3);

    // Per-ray setup in grid space: clip to the grid, the packet's ζ range and slope bounds.
    let mut zeta_lo = f64::INFINITY;
    let mut zeta_hi = f64::NEG_INFINITY;
    let mut su = (f64::INFINITY, f64::NEG_INFINITY);
    let mut sv = (f64::INFINITY, f64::NEG_INFINITY);
    buf.live.clear();
    for (i, r) in buf.rays.iter_mut().enumerate() {
        let o = l.grid_point(r.ray.origin.as_dvec3());
        let d = r.ray.dir.as_dvec3() * l.inv_cell;
        r.o = o;
        r.inv_dk = 1.0 / d[k];
        let Some((te, tx)) = clip_to_grid(l, o, d, r.ray.t_min as f64, r.ray.t_max as f64) else {
            r.t_exit = f64::NEG_INFINITY;
            continue;
        };
        r.t_exit = tx;
        zeta_lo = zeta_lo.min(sk * (o[k] + te * d[k]));
        zeta_hi = zeta_hi.max(sk * (o[k] + tx * d[k]));
        let inv = 1.0 / d[k].abs();
        su = (su.0.min(d[u] * inv), su.1.max(d[u] * inv));
        sv = (sv.0.min(d[v] * inv), sv.1.max(d[v] * inv));
        buf.live.push(i as u16);
    }
    if buf.live.is_empty() {
        return;
    }
    // Offsets a_r at ζ_ref = ζ_lo.
    let zeta_ref = zeta_lo;
    let mut au = (f64::INFINITY, f64::NEG_INFINITY);
    let mut av = (f64::INFINITY, f64::NEG_INFINITY);
    for &i in &buf.live {
        let r = &buf.rays[i as usize];
        let dz = zeta_ref - sk * r.o[k];
        let d = r.ray.dir.as_dvec3() * l.inv_cell;
        let inv = 1.0 / d[k].abs();
        let (a_u, a_v) = (r.o[u] + dz * d[u] * inv, r.o[v] + dz * d[v] * inv);
        au = (au.0.min(a_u), au.1.max(a_u));
        av = (av.0.min(a_v), av.1.max(a_v));
    }

    // World-space frustum planes for culling.
    let planes = (common && grid.config.frustum_cull).then(|| {
        let mut ws = [
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::INFINITY,
            f32::NEG_INFINITY,
        ];
        for &i in &buf.live {
            let d = buf.rays[i as usize].ray.dir;
            let inv = 1.0 / d[k].abs();
            ws[0] = ws[0].min(d[u] * inv);
            ws[1] = ws[1].max(d[u] * inv);
            ws[2] = ws[2].min(d[v] * inv);
            ws[3] = ws[3].max(d[v] * inv);
        }
        Planes {
            o: buf.rays[buf.live[0] as usize].ray.origin,
            k,
            u,
            v,
            sk: sk as f32,
            s: [
                widen_lo(ws[0]),
                widen_hi(ws[1]),
                widen_lo(ws[2]),
                widen_hi(ws[3]),
            ],
        }
    });

    // 4-ray groups of the live rays.
    buf.groups.clear();
    for chunk in buf.live.chunks(4) {
        let mut lanes = [Ray::new(Vec3A::ZERO, Vec3A::ZERO); 4];
        let mut idx = [chunk[0]; 4];
        let mut t_max = [f32::NEG_INFINITY; 4];
        for (j, &i) in chunk.iter().enumerate() {
            lanes[j] = buf.rays[i as usize].ray;
            idx[j] = i;
            t_max[j] = lanes[j].t_max;
        }
        buf.groups.push(Group {
            pre: RayPre4::new(&Ray4::from_rays(&lanes)),
            t_max: F32x4::from_array(t_max),
            idx,
            live: (1u32 << chunk.len()) - 1,
        });
    }

    let rk = l.res[k] as i64;
    let top = rk - 1;
    let z_of = |zeta: f64| sk * zeta;
    let (k_first, k_last) = (
        cell_floor(z_of(zeta_lo), top as f64) as i64,
        cell_floor(z_of(zeta_hi), top as f64) as i64,
    );
    let step: i64 = if sk > 0.0 { 1 } else { -1 };
    let stamp = s.next_stamp(frame.len());
    let (ru, rv) = (l.res[u] as f64, l.res[v] as f64);
    let (stride_k, stride_u, stride_v) = (l.stride[k], l.stride[u], l.stride[v]);
    let mut slab = k_first;
    loop {
        // Planes of slab `slab` in ζ, near then far.
        let (z_near, z_far) = if sk > 0.0 {
            (slab as f64, slab as f64 + 1.0)
        } else {
            (slab as f64 + 1.0, slab as f64)
        };
        // Retire rays whose hit lies before this slab, or whose range ended.
        let rays = &buf.rays;
        let mut any = false;
        for g in buf.groups.iter_mut().filter(|g| g.live != 0) {
            let mut tm = g.t_max.to_array();
            for lane in 0..4 {
                if g.live & (1 << lane) == 0 {
                    continue;
                }
                let r = &rays[g.idx[lane] as usize];
                let t_near = (z_near - r.o[k]) * r.inv_dk;
                if t_near > r.t_exit || r.best.is_some_and(|h| (h.t as f64) < t_near) {
                    g.live &= !(1 << lane);
                    tm[lane] = f32::NEG_INFINITY;
                }
            }
            g.t_max = F32x4::from_array(tm);
            any |= g.live != 0;
        }
        if !any {
            break;
        }
        crate::count!(s, steps += 1);
        let da = (sk * z_near - zeta_ref).max(0.0);
        let db = (sk * z_far - zeta_ref).min(zeta_hi - zeta_ref).max(da);
        let ulo = au.0 + (da * su.0).min(db * su.0) - CELL_EPS;
        let uhi = au.1 + (da * su.1).max(db * su.1) + CELL_EPS;
        let vlo = av.0 + (da * sv.0).min(db * sv.0) - CELL_EPS;
        let vhi = av.1 + (da * sv.1).max(db * sv.1) + CELL_EPS;
        if uhi >= 0.0 && ulo < ru && vhi >= 0.0 && vlo < rv {
            let i0 = cell_floor(ulo, ru - 1.0) as usize;
            let i1 = cell_floor(uhi, ru - 1.0) as usize;
            let j0 = cell_floor(vlo, rv - 1.0) as usize;
            let j1 = cell_floor(vhi, rv - 1.0) as usize;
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
                        if let Some(p) = &planes {
                            if p.culls(t) {
                                crate::count!(s, culled += 1);
                                continue;
                            }
                        }
                        // Tried: a per-group frustum cull before this test; twister 100K 1024²
                        // CGT 8×8 stayed at 152–167 ms trace (was 166), so it was dropped.
                        for g in buf.groups.iter_mut().filter(|g| g.live != 0) {
                            crate::count!(s, tri_tests += g.live.count_ones());
                            let (ok, th, tu, tv) =
                                intersect_tri4(&g.pre, t[0], t[1], t[2], g.t_max);
                            let mut m = ok.bitmask() & g.live;
                            if m == 0 {
                                continue;
                            }
                            let (th, tu, tv) = (th.to_array(), tu.to_array(), tv.to_array());
                            let mut tm = g.t_max.to_array();
                            while m != 0 {
                                let lane = m.trailing_zeros() as usize;
                                m &= m - 1;
                                let hit = Hit {
                                    t: th[lane],
                                    tri,
                                    mesh: 0,
                                    u: tu[lane],
                                    v: tv[lane],
                                };
                                let r = &mut buf.rays[g.idx[lane] as usize];
                                if r.best.is_none_or(|b| hit.closer_than(&b)) {
                                    tm[lane] = hit.t;
                                    r.best = Some(hit);
                                }
                            }
                            g.t_max = F32x4::from_array(tm);
                        }
                    }
                }
            }
        }
        if slab == k_last {
            break;
        }
        slab += step;
    }
    for r in buf.rays.iter_mut() {
        if let Some(h) = &mut r.best {
            h.mesh = frame.mesh_of(h.tri);
        }
    }
}
