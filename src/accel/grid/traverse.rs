//! Single-ray 3D-DDA (Amanatides & Woo, "A Fast Voxel Traversal Algorithm for Ray Tracing",
//! Eurographics 1987): after clipping the ray to the grid box, step to the neighbour across the
//! nearest of the three next cell planes, `t_next_a = (c_a + [s_a > 0] − o_a) / d_a` in grid
//! coordinates. A hit ends the walk only once it lies before the current cell's exit
//! (`t_hit ≤ min_a t_next_a`): a triangle hit beyond the exit may be beaten by one in a later cell.
//! Per-ray mailboxing: one stamp per ray in the thread's mailbox.

use super::{cell_floor, Grid, GridScratch, Layout, CELL_EPS};
use crate::geom::kernel::{TriKernel, Watertight};
use crate::math::{Hit, Ray};
use crate::scene::hit_filter::accept_hit;
use crate::scene::Frame;
use glam::DVec3;

/// Clips the grid-space ray `o + t·d` to the grid box widened by [`CELL_EPS`], within
/// `[t0, t1]` (inclusive slab test, NaN-safe ordering; Tavian Barnes 2022).
#[inline]
pub(super) fn clip_to_grid(l: &Layout, o: DVec3, d: DVec3, t0: f64, t1: f64) -> Option<(f64, f64)> {
    let mut t0 = t0;
    let mut t1 = t1;
    for a in 0..3 {
        let inv = 1.0 / d[a];
        let ta = (-CELL_EPS - o[a]) * inv;
        let tb = (l.res[a] as f64 + CELL_EPS - o[a]) * inv;
        t0 = ta.max(t0).min(tb.max(t0));
        t1 = ta.min(t1).max(tb.min(t1));
    }
    (t0 <= t1).then_some((t0, t1))
}

/// The closest hit of `ray` through `grid` by 3D-DDA, with the exact kernel.
#[inline]
pub(super) fn intersect_dda(
    grid: &Grid,
    frame: &Frame,
    ray: &Ray,
    s: &mut GridScratch,
) -> Option<Hit> {
    intersect_dda_with::<Watertight>(grid, frame, ray, s)
}

/// The closest hit of `ray` through `grid` by 3D-DDA, testing triangles with kernel `K`.
pub(super) fn intersect_dda_with<K: TriKernel>(
    grid: &Grid,
    frame: &Frame,
    ray: &Ray,
    s: &mut GridScratch,
) -> Option<Hit> {
    if !ray.is_valid() || grid.is_empty() {
        return None;
    }
    crate::count!(s, rays += 1);
    let l = &grid.layout;
    let o = l.grid_point(ray.origin.as_dvec3());
    let d = ray.dir.as_dvec3() * l.inv_cell;
    let (t_enter, t_exit) = clip_to_grid(l, o, d, ray.t_min as f64, ray.t_max as f64)?;
    let p = o + d * t_enter;
    let mut c = [0i64; 3];
    let mut step = [0i64; 3];
    let mut inv = [0f64; 3];
    let mut t_next = [f64::INFINITY; 3];
    for a in 0..3 {
        c[a] = cell_floor(p[a], (l.res[a] - 1) as f64) as i64;
        inv[a] = 1.0 / d[a];
        if d[a] > 0.0 {
            step[a] = 1;
            t_next[a] = (c[a] as f64 + 1.0 - o[a]) * inv[a];
        } else if d[a] < 0.0 {
            step[a] = -1;
            t_next[a] = (c[a] as f64 - o[a]) * inv[a];
        }
    }
    let stamp = s.next_stamp(frame.len());
    let mut pre = K::pre(ray);
    let mut best: Option<Hit> = None;
    loop {
        crate::count!(s, cells += 1);
        crate::count!(s, steps += 1);
        let idx =
            c[0] as usize * l.stride[0] + c[1] as usize * l.stride[1] + c[2] as usize * l.stride[2];
        for &tri in grid.cell_tris(idx) {
            let mb = &mut s.mailbox[tri as usize];
            if *mb == stamp && grid.config.mailbox {
                crate::count!(s, mailbox_hits += 1);
                continue;
            }
            *mb = stamp;
            crate::count!(s, tri_tests += 1);
            let [a, b, cc] = frame.tri(tri);
            let h = K::intersect(&pre, a, b, cc);
            if let Some(h) = h.filter(|_| accept_hit(frame, tri, [a, b, cc], ray.origin, ray.dir)) {
                let hit = h.hit(tri, 0);
                if best.is_none_or(|bh| hit.closer_than(&bh)) {
                    K::set_t_max(&mut pre, h.t);
                    best = Some(hit);
                }
            }
        }
        let a = if t_next[0] <= t_next[1] && t_next[0] <= t_next[2] {
            0
        } else if t_next[1] <= t_next[2] {
            1
        } else {
            2
        };
        let t_cell_exit = t_next[a];
        if best.is_some_and(|h| h.t as f64 <= t_cell_exit) || t_cell_exit > t_exit {
            break;
        }
        c[a] += step[a];
        if c[a] < 0 || c[a] >= l.res[a] as i64 {
            break;
        }
        t_next[a] = (c[a] as f64 + if step[a] > 0 { 1.0 } else { 0.0 } - o[a]) * inv[a];
    }
    best.map(|h| Hit {
        mesh: frame.mesh_of(h.tri),
        ..h
    })
}
