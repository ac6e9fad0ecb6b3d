//! Per-frame grid rebuild: bounds of the frame's vertices, resolution, each triangle's cell range
//! (degenerate triangles left out, see [`crate::geom::is_degenerate`]), count pass, prefix sum,
//! fill pass (Wald et al. 2006, §"grid rebuild"; resolution after Cleary & Wyvill 1988:
//! `R_i = d_i · ∛(λN / V)`). Exact triangle–box overlap after Akenine-Möller, "Fast 3D
//! triangle-box overlap testing" (JGT 6(1), 2001): separating axes = 3 box normals, the triangle
//! normal and the 9 cross products of box and triangle edges.
//!
//! The count and fill passes split the outermost index axis into one slab of cells per thread;
//! each slab scans all triangles' cell ranges in order, so cell lists come out ascending and identical for
//! any thread count, with no atomics.

use super::{cell_floor, Grid, Layout, CELL_EPS};
use crate::accel::UpdateStats;
use crate::error::{Error, Result};
use crate::geom::is_degenerate;
use crate::math::Aabb;
use crate::scene::Frame;
use glam::DVec3;

/// Default cells per triangle. Measured with `GRID_REPORT=lambda cargo bench --bench grid` (frame time
/// = rebuild + CGT 8×8 trace, wave/marbles/twister at 16K and 100K); the paper's range is 3..5.
pub const DEFAULT_LAMBDA: f32 = 2.0;
/// Largest resolution along one axis.
pub const MAX_RES: u32 = 4096;
/// Largest number of cells (64 MiB of offsets).
pub const MAX_CELLS: usize = 1 << 24;

/// Triangles per parallel chunk of the box pass; below it the build runs on one thread.
#[cfg(feature = "parallel")]
const PAR_MIN_TRIS: usize = 8192;

/// Cells per axis for `n` triangles in a box of extents `extent`, `lambda` cells per triangle.
/// Axes of zero (or relatively negligible) extent get one cell and the cube root becomes a root
/// of the remaining dimension, so flat scenes still get `≈ λN` cells; no triangle gives `[1,1,1]`.
pub fn resolution(extent: DVec3, n: usize, lambda: f64) -> [u32; 3] {
    let e = extent.to_array();
    let emax = e.iter().copied().fold(0.0f64, f64::max);
    if n == 0 || !(emax.is_finite() && emax > 0.0) || !(lambda.is_finite() && lambda > 0.0) {
        return [1, 1, 1];
    }
    let live: Vec<bool> = e.iter().map(|&d| d > emax * 1e-6).collect();
    let k = live.iter().filter(|&&l| l).count() as i32;
    let vol: f64 = (0..3).filter(|&a| live[a]).map(|a| e[a]).product();
    let target = (lambda * n as f64).min(MAX_CELLS as f64);
    // Cell edge s with vol / s^k = target.
    let mut s = (vol / target).powf(1.0 / k as f64);
    let mut res = [1u32; 3];
    for _ in 0..4 {
        for a in 0..3 {
            res[a] = if live[a] {
                // The tiny bump keeps exact quotients (20.0 computed as 19.999…) from losing a cell.
                ((e[a] / s * (1.0 + 1e-9)).floor()).clamp(1.0, MAX_RES as f64) as u32
            } else {
                1
            };
        }
        let cells: f64 = res.iter().map(|&r| r as f64).product();
        if cells <= MAX_CELLS as f64 {
            break;
        }
        s *= (cells / MAX_CELLS as f64).powf(1.0 / k as f64) * 1.0001;
    }
    res
}

/// True when the triangle `(a, b, c)` overlaps the closed box `center ± half` (separating axis
/// test in f64; touching counts as overlap).
pub fn tri_box_overlap(center: DVec3, half: DVec3, a: DVec3, b: DVec3, c: DVec3) -> bool {
    let v = [a - center, b - center, c - center];
    // Box normals.
    for ax in 0..3 {
        let lo = v[0][ax].min(v[1][ax]).min(v[2][ax]);
        let hi = v[0][ax].max(v[1][ax]).max(v[2][ax]);
        if lo > half[ax] || hi < -half[ax] {
            return false;
        }
    }
    let e = [v[1] - v[0], v[2] - v[1], v[0] - v[2]];
    // Triangle normal.
    let n = e[0].cross(e[1]);
    let r = half.x * n.x.abs() + half.y * n.y.abs() + half.z * n.z.abs();
    let d = n.dot(v[0]);
    if d.abs() > r * (1.0 + 1e-12) + 1e-300 {
        return false;
    }
    // Edge cross products.
    let units = [DVec3::X, DVec3::Y, DVec3::Z];
    for ei in e {
        for u in units {
            let axis = u.cross(ei);
            let p = [axis.dot(v[0]), axis.dot(v[1]), axis.dot(v[2])];
            let lo = p[0].min(p[1]).min(p[2]);
            let hi = p[0].max(p[1]).max(p[2]);
            let r = half.x * axis.x.abs() + half.y * axis.y.abs() + half.z * axis.z.abs();
            let slack = r * 1e-12;
            if lo > r + slack || hi < -r - slack {
                return false;
            }
        }
    }
    true
}

/// Inclusive cell range of a box, widened by [`CELL_EPS`], clamped to the grid.
#[inline]
pub(super) fn cell_range(l: &Layout, b: &Aabb) -> ([u32; 3], [u32; 3]) {
    let lo = l.grid_point(b.min.as_dvec3());
    let hi = l.grid_point(b.max.as_dvec3());
    let mut cl = [0u32; 3];
    let mut ch = [0u32; 3];
    for a in 0..3 {
        let top = (l.res[a] - 1) as f64;
        cl[a] = cell_floor(lo[a] - CELL_EPS, top);
        ch[a] = cell_floor(hi[a] + CELL_EPS, top);
    }
    (cl, ch)
}

/// Calls `f(flat cell index)` for every cell of triangle `i` whose outer coordinate lies in
/// `outer_lo..outer_hi`, in ascending index order.
#[inline]
fn for_each_cell(
    l: &Layout,
    frame: &Frame,
    exact: bool,
    i: u32,
    range: &[u16; 6],
    (outer_lo, outer_hi): (u32, u32),
    mut f: impl FnMut(usize),
) {
    let mut lo = [range[0] as u32, range[1] as u32, range[2] as u32];
    let mut hi = [range[3] as u32, range[4] as u32, range[5] as u32];
    let o = l.outer;
    lo[o] = lo[o].max(outer_lo);
    hi[o] = hi[o].min(outer_hi.saturating_sub(1));
    if lo[o] > hi[o] || outer_lo >= outer_hi {
        return;
    }
    // Axis order by stride: inner (stride 1), middle, outer.
    let (a0, a1) = match o {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    };
    let (inner, mid) = if l.stride[a0] <= l.stride[a1] {
        (a0, a1)
    } else {
        (a1, a0)
    };
    let single = lo == hi;
    let verts = if exact && !single {
        let [p, q, r] = frame.tri(i);
        Some((p.as_dvec3(), q.as_dvec3(), r.as_dvec3()))
    } else {
        None
    };
    let (so, sm, si) = (l.stride[o], l.stride[mid], l.stride[inner]);
    let Some((p, q, r)) = verts else {
        // Box overlap: every cell of the range, the flat index stepped by the strides.
        for z in lo[o]..=hi[o] {
            for y in lo[mid]..=hi[mid] {
                let row = z as usize * so + y as usize * sm;
                for x in lo[inner]..=hi[inner] {
                    f(row + x as usize * si);
                }
            }
        }
        return;
    };
    let half = l.cell * (0.5 + CELL_EPS);
    for z in lo[o]..=hi[o] {
        for y in lo[mid]..=hi[mid] {
            for x in lo[inner]..=hi[inner] {
                let mut c = [0u32; 3];
                c[o] = z;
                c[mid] = y;
                c[inner] = x;
                let centre =
                    l.origin + (DVec3::new(c[0] as f64, c[1] as f64, c[2] as f64) + 0.5) * l.cell;
                if tri_box_overlap(centre, half, p, q, r) {
                    f(l.index(c));
                }
            }
        }
    }
}

/// Fills `ranges` with the inclusive cell range of every triangle's box, read straight from the
/// frame's vertices (an empty range, `lo > hi`, for a degenerate triangle: collinear or with a
/// non-finite vertex, [`is_degenerate`]), in parallel under the `parallel` feature. Returns the
/// number of triangles kept; errors on a vertex index out of range. `MAX_RES` is 4096, so `u16`
/// holds every index.
fn triangle_ranges(l: &Layout, frame: &Frame, ranges: &mut Vec<[u16; 6]>) -> Result<usize> {
    const _: () = assert!(MAX_RES as usize <= u16::MAX as usize + 1);
    const EMPTY: [u16; 6] = [u16::MAX, u16::MAX, u16::MAX, 0, 0, 0];
    let npos = frame.positions.len();
    ranges.resize(frame.len(), EMPTY);
    let chunk = |(ci, ch): (usize, &mut [[u16; 6]]), size: usize| -> (usize, bool) {
        let (mut kept, mut bad) = (0usize, false);
        for (j, r) in ch.iter_mut().enumerate() {
            let t = frame.triangles[ci * size + j];
            if t.iter().any(|&v| v as usize >= npos) {
                bad = true;
                *r = EMPTY;
                continue;
            }
            let [p, q, w] = t.map(|v| frame.positions[v as usize]);
            *r = if is_degenerate(p, q, w) {
                EMPTY
            } else {
                kept += 1;
                let (lo, hi) = cell_range(l, &Aabb::new(p.min(q).min(w), p.max(q).max(w)));
                [
                    lo[0] as u16,
                    lo[1] as u16,
                    lo[2] as u16,
                    hi[0] as u16,
                    hi[1] as u16,
                    hi[2] as u16,
                ]
            };
        }
        (kept, bad)
    };
    let merge = |a: (usize, bool), b: (usize, bool)| (a.0 + b.0, a.1 | b.1);
    let n = frame.len();
    #[cfg(feature = "parallel")]
    let r = {
        use rayon::prelude::*;
        if n >= PAR_MIN_TRIS {
            let size = n.div_ceil(rayon::current_num_threads() * 4).max(1024);
            ranges
                .par_chunks_mut(size)
                .enumerate()
                .map(|c| chunk(c, size))
                .reduce(|| (0, false), merge)
        } else {
            chunk((0, &mut ranges[..]), n.max(1))
        }
    };
    #[cfg(not(feature = "parallel"))]
    let r = chunk((0, &mut ranges[..]), n.max(1));
    let _ = merge;
    if r.1 {
        return Err(Error::InvalidScene(format!(
            "a triangle index is out of range ({npos} vertices)"
        )));
    }
    Ok(r.0)
}

/// Number of slabs the count and fill passes use.
fn slab_count(n: usize, outer_res: u32) -> usize {
    #[cfg(feature = "parallel")]
    {
        if n >= PAR_MIN_TRIS {
            return rayon::current_num_threads().clamp(1, outer_res.max(1) as usize);
        }
    }
    let _ = (n, outer_res);
    1
}

/// Runs `f` over `items`, in parallel under the `parallel` feature; results in order.
fn run<T: Send, R: Send>(items: Vec<T>, f: impl Fn(T) -> R + Sync + Send) -> Vec<R> {
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        if items.len() > 1 {
            return items.into_par_iter().map(f).collect();
        }
    }
    items.into_iter().map(f).collect()
}

/// The box of the frame's finite vertices (the grid's extent; a vertex that only degenerate
/// triangles use may widen it, which costs cells, never a hit), in parallel chunks.
fn vertex_bounds(frame: &Frame) -> Aabb {
    let chunk = |vs: &[glam::Vec3A]| {
        vs.iter()
            .filter(|v| v.is_finite())
            .fold(Aabb::EMPTY, |b, &v| Aabb::new(b.min.min(v), b.max.max(v)))
    };
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        let n = frame.positions.len();
        if n >= PAR_MIN_TRIS {
            let size = n.div_ceil(rayon::current_num_threads() * 2).max(4096);
            return frame
                .positions
                .par_chunks(size)
                .map(chunk)
                .reduce(|| Aabb::EMPTY, Aabb::union);
        }
    }
    chunk(&frame.positions)
}

/// The grid geometry for scene bounds `b` holding `n` triangles.
fn layout_for(b: &Aabb, n: usize, lambda: f64, fixed: Option<[u32; 3]>) -> Layout {
    let min = b.min.as_dvec3();
    let extent = b.max.as_dvec3() - min;
    let mut res = resolution(extent, n, lambda);
    if let Some(f) = fixed {
        let mut cells = 1usize;
        for a in 0..3 {
            res[a] = if extent[a] > 0.0 {
                f[a].clamp(1, MAX_RES)
            } else {
                1
            };
            cells *= res[a] as usize;
        }
        if cells > MAX_CELLS {
            res = resolution(extent, n, lambda);
        }
    }
    let emax = extent.max_element();
    // A flat axis gets one cell of a positive size so grid coordinates stay finite.
    let mut flat = [0.0f64; 3];
    for (a, f) in flat.iter_mut().enumerate() {
        let other = (0..3)
            .filter(|&o| o != a && extent[o] > 0.0)
            .map(|o| extent[o] / res[o] as f64)
            .fold(0.0f64, f64::max);
        *f = if other > 0.0 { other } else { 1.0f64.max(emax) };
    }
    let cell = DVec3::from_array(std::array::from_fn(|a| {
        if extent[a] > 0.0 {
            extent[a] / res[a] as f64
        } else {
            flat[a]
        }
    }));
    let outer = if res[0] >= res[1] && res[0] >= res[2] {
        0
    } else if res[1] >= res[2] {
        1
    } else {
        2
    };
    let (inner, mid) = match outer {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    };
    let mut stride = [0usize; 3];
    stride[inner] = 1;
    stride[mid] = res[inner] as usize;
    stride[outer] = res[inner] as usize * res[mid] as usize;
    Layout {
        origin: min,
        cell,
        inv_cell: DVec3::ONE / cell,
        res,
        stride,
        outer,
    }
}

/// One slab of the fill pass: outer range, first reference, its offset slots and ids.
type FillPart<'a> = (u32, u32, u32, &'a mut [u32], &'a mut [u32]);

impl Grid {
    /// Rebuilds the grid for `frame`, reusing every buffer.
    pub(super) fn rebuild(&mut self, frame: &Frame) -> Result<UpdateStats> {
        if frame.len() > u32::MAX as usize - 1 {
            return Err(Error::InvalidScene(format!(
                "{} triangles exceed the grid's u32 ids",
                frame.len()
            )));
        }
        self.tri_count = 0;
        let bounds = vertex_bounds(frame);
        let empty = |g: &mut Grid| {
            g.layout = Layout::EMPTY;
            g.cell_start.clear();
            g.cell_start.push(0);
            g.tri_ids.clear();
            g.tri_count = frame.len();
            g.stats()
        };
        if frame.is_empty() || !bounds.is_valid() {
            // Still check the indices: a broken frame is an error, not an empty grid.
            if frame
                .triangles
                .iter()
                .flatten()
                .any(|&v| v as usize >= frame.positions.len())
            {
                return Err(Error::InvalidScene(format!(
                    "a triangle index is out of range ({} vertices)",
                    frame.positions.len()
                )));
            }
            return Ok(empty(self));
        }
        // N in the resolution formula: all triangles of the frame (degenerate ones are found in
        // the same pass that needs the layout).
        let l = layout_for(
            &bounds,
            frame.len(),
            self.config.lambda as f64,
            self.config.fixed_res,
        );
        if triangle_ranges(&l, frame, &mut self.ranges)? == 0 {
            return Ok(empty(self));
        }
        let cells = l.cells();
        let outer_res = l.res[l.outer];
        let outer_stride = l.stride[l.outer];
        let slabs = slab_count(frame.len(), outer_res);
        let bounds_of = |s: usize| (outer_res as usize * s / slabs) as u32;
        let exact = self.config.exact_overlap;
        let ranges = &self.ranges[..];

        // Count pass: slot c+1 of cell_start counts cell c; then an exclusive prefix per slab.
        self.cell_start.resize(cells + 1, 0);
        self.cell_start[0] = 0;
        let mut parts: Vec<(u32, u32, &mut [u32])> = Vec::with_capacity(slabs);
        let mut rest = &mut self.cell_start[1..];
        for s in 0..slabs {
            let (z0, z1) = (bounds_of(s), bounds_of(s + 1));
            let (head, tail) = rest.split_at_mut((z1 - z0) as usize * outer_stride);
            parts.push((z0, z1, head));
            rest = tail;
        }
        let totals = run(parts, |(z0, z1, slots)| {
            slots.fill(0);
            let base = z0 as usize * outer_stride;
            // Invalid boxes have empty ranges, so only the 12-byte ranges are read.
            for (i, r) in ranges.iter().enumerate() {
                for_each_cell(&l, frame, exact, i as u32, r, (z0, z1), |c| {
                    slots[c - base] += 1
                });
            }
            let mut sum = 0u32;
            for v in slots.iter_mut() {
                let c = *v;
                *v = sum;
                sum += c;
            }
            sum as usize
        });
        let total: usize = totals.iter().sum();
        if total > u32::MAX as usize {
            return Err(Error::InvalidScene(format!(
                "{total} cell references exceed the grid's u32 offsets"
            )));
        }
        self.tri_ids.resize(total, 0);

        // Fill pass: each slab writes its own id range; slots become cell ends, then global.
        let mut parts: Vec<FillPart> = Vec::with_capacity(slabs);
        let mut rest = &mut self.cell_start[1..];
        let mut ids = &mut self.tri_ids[..];
        let mut base_ref = 0u32;
        for (s, &t) in totals.iter().enumerate() {
            let (z0, z1) = (bounds_of(s), bounds_of(s + 1));
            let (head, tail) = rest.split_at_mut((z1 - z0) as usize * outer_stride);
            let (ih, it) = ids.split_at_mut(t);
            parts.push((z0, z1, base_ref, head, ih));
            rest = tail;
            ids = it;
            base_ref += t as u32;
        }
        run(parts, |(z0, z1, base_ref, slots, ids)| {
            let base = z0 as usize * outer_stride;
            for (i, r) in ranges.iter().enumerate() {
                for_each_cell(&l, frame, exact, i as u32, r, (z0, z1), |c| {
                    let s = &mut slots[c - base];
                    ids[*s as usize] = i as u32;
                    *s += 1;
                });
            }
            for v in slots.iter_mut() {
                *v += base_ref;
            }
        });
        self.layout = l;
        self.tri_count = frame.len();
        Ok(self.stats())
    }

    fn stats(&self) -> UpdateStats {
        UpdateStats {
            memory_bytes: self.capacity_bytes(),
            nodes: self.layout.cells(),
            refs: self.tri_ids.len(),
        }
    }
}
