//! Per-frame grid rebuild: bounds of the frame's vertices, resolution, each triangle's cell range
//! (degenerate triangles left out, see [`crate::geom::is_degenerate`]), count pass, prefix sum,
//! fill pass (Wald et al. 2006, §"grid rebuild"; resolution after Cleary & Wyvill 1988:
//! `R_i = d_i · ∛(λN / V)`). With [`GridConfig::exact_overlap`](super::GridConfig), a triangle
//! goes only into the cells it overlaps (Akenine-Möller's separating-axis test,
//! `crate::geom::tri_box`).
//!
//! Parallel without atomics, and the same cell lists (ascending triangle ids) for any thread
//! count: pass 1 splits the triangles into chunks (a few per thread, so a thread that gets
//! less of its core hands work to the others), each appending its references `(cell,
//! triangle)` to one bin per *fill slab* (slabs of outer-axis cells, as many as chunks); pass 2
//! has each slab counting-sort its bins, chunk by chunk, into its own part of the id array and
//! of `cell_start`. Every triangle's vertices are read once per frame, every reference is
//! written twice (its bin, its place), and no array of the grid's size is needed beyond
//! `cell_start`. Bins are cache-line aligned (no two chunks write one line), and a range of at
//! most 2×2×2 cells (nearly every triangle at λ ≈ 2) is written without a branch
//! ([`Bin::push_small`]). Cell ranges are computed in f32 lanes ([`FastMap`], with a margin
//! proven to cover the rounding) unless the layout's scale needs the f64 path.

use super::{cell_floor, Grid, Layout, OccRect, CELL_EPS, OCC_EMPTY};
use crate::accel::UpdateStats;
use crate::error::{Error, Result};
use crate::geom::is_degenerate;
use crate::geom::tri_box::tri_box_overlap;
use crate::math::Aabb;
use crate::scene::Frame;
use crate::simd::F32x4;
use glam::{DVec3, Vec3A};

/// Default cells per triangle. Measured with `GRID_REPORT=lambda cargo bench --bench grid` (frame
/// time = rebuild + CGT 16×16 trace, wave/marbles/twister at 16K and 100K, 1024²); the paper's
/// range is 3..5. Flat within the machine's noise for λ = 1.5..4, λ = 1 up to 45 % slower
/// (docs/experiments.md#grid-lambda).
pub(crate) const DEFAULT_LAMBDA: f32 = 2.0;
/// Largest resolution along one axis.
pub(crate) const MAX_RES: u32 = 4096;
/// Largest number of cells (64 MiB of offsets).
pub(crate) const MAX_CELLS: usize = 1 << 24;

/// References a chunk's large triangles (past the 2×2×2 path) may add per triangle of the chunk
/// (plus [`REFS_PER_CELL`] per cell) before the grid is coarsened; normal scenes stay far below.
const REFS_PER_TRIANGLE: usize = 16;
/// References per cell allowed besides [`REFS_PER_TRIANGLE`], shared by the chunks (a few large
/// triangles, e.g. a floor, may cross every cell of a slice several times over).
const REFS_PER_CELL: usize = 8;

/// Triangles per parallel chunk of the box pass; below it the build runs on one thread.
#[cfg(feature = "parallel")]
const PAR_MIN_TRIS: usize = 8192;

/// Cells per axis for `n` triangles in a box of extents `extent`, `lambda` cells per triangle.
/// Axes of zero (or relatively negligible) extent get one cell and the cube root becomes a root
/// of the remaining dimension, so flat scenes still get `≈ λN` cells; no triangle gives `[1,1,1]`.
pub(crate) fn resolution(extent: DVec3, n: usize, lambda: f64) -> [u32; 3] {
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

/// The two axes other than `o`, lower first.
#[inline(always)]
pub(super) const fn others(o: usize) -> (usize, usize) {
    match o {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    }
}

/// Calls `f(flat cell index)` for every cell of the inclusive range `r` (`lo[3]` then `hi[3]`,
/// natural axis order, `stride` the layout's, `O` its outer axis, a constant so the
/// per-triangle code has no axis logic), outer planes in ascending order (so indices ascend
/// from plane to plane; within a plane any order: each cell gets the triangle once).
#[inline(always)]
fn box_cells<const O: usize>(stride: &[usize; 3], r: &[u16; 6], mut f: impl FnMut(usize)) {
    let (a, b) = others(O);
    let (zlo, zhi) = (r[O] as u32, r[3 + O] as u32);
    let na = (r[3 + a] as usize + 1).saturating_sub(r[a] as usize);
    let nb = (r[3 + b] as usize + 1).saturating_sub(r[b] as usize);
    let (sa, sb, so) = (stride[a], stride[b], stride[O]);
    let mut plane = zlo as usize * so + r[a] as usize * sa + r[b] as usize * sb;
    for _ in zlo..zhi + 1 {
        let mut row = plane;
        for _ in 0..nb {
            let mut c = row;
            for _ in 0..na {
                f(c);
                c += sa;
            }
            row += sb;
        }
        plane += so;
    }
}

/// Like [`box_cells`], but only the cells that triangle `i` itself overlaps
/// ([`tri_box_overlap`], in f64), in ascending order (the exact-overlap build).
fn exact_cells(l: &Layout, frame: &Frame, i: u32, r: &[u16; 6], mut f: impl FnMut(usize)) {
    let o = l.outer;
    let (zlo, zhi) = (r[o] as u32, r[3 + o] as u32);
    let [p, q, w] = frame.tri(i);
    let (p, q, w) = (p.as_dvec3(), q.as_dvec3(), w.as_dvec3());
    let half = l.cell * (0.5 + CELL_EPS);
    let (mid, inner) = l.mid_inner();
    for z in zlo..=zhi {
        for y in r[mid] as u32..=r[3 + mid] as u32 {
            for x in r[inner] as u32..=r[3 + inner] as u32 {
                let mut c = [0u32; 3];
                c[o] = z;
                c[mid] = y;
                c[inner] = x;
                let centre =
                    l.origin + (DVec3::new(c[0] as f64, c[1] as f64, c[2] as f64) + 0.5) * l.cell;
                if tri_box_overlap(centre, half, p, q, w) {
                    f(l.index(c));
                }
            }
        }
    }
}

/// Every cell of triangle `i` (range `r`), in ascending order: [`exact_cells`]
/// with `exact` unless the range is one cell, else [`box_cells`].
#[inline(always)]
fn cells_of<const O: usize>(
    l: &Layout,
    frame: &Frame,
    exact: bool,
    i: u32,
    r: &[u16; 6],
    f: impl FnMut(usize),
) {
    if exact && r[..3] != r[3..] {
        exact_cells(l, frame, i, r, f)
    } else {
        box_cells::<O>(&l.stride, r, f)
    }
}

/// The cell mapping `g = (p − origin)·inv_cell` in f32 lanes, with a margin that covers its
/// rounding, so a triangle's f32 cell range contains its f64 range widened by [`CELL_EPS`].
///
/// Bound: `origin` is the box of the frame's f32 vertices, so `p − origin` is one f32 rounding
/// of a value in `[0, extent]`; `inv_cell` rounded to f32 is one more, the product a third, so
/// `|g̃ − g| ≤ 3.0001·2⁻²⁴·|g|` with `|g| ≤ R` (`R` the largest resolution; vertices lie in the
/// box); adding or subtracting the margin rounds once more, `≤ 2⁻²⁴·2R`. The margin is
/// `CELL_EPS + 8·2⁻²⁴·R ≥ CELL_EPS + 5.0001·2⁻²⁴·R`. Used only when every cell edge lies in
/// `[2⁻¹⁰⁰, 2¹⁰⁰]`, so no lane overflows or loses precision to subnormals (a subnormal `p −
/// origin` is off by at most `2⁻¹⁴⁹·2¹⁰⁰` cells); other layouts take the f64 path.
#[derive(Clone, Copy, Debug)]
struct FastMap {
    origin: F32x4,
    inv: F32x4,
    top: F32x4,
    margin: F32x4,
}

/// A triangle box's inclusive cell range (`lo[3]` then `hi[3]`), widened by [`CELL_EPS`]:
/// [`FastMap`] in f32 lanes, or [`F64Map`]; a type parameter of pass 1 so its loop has no
/// per-triangle test of which.
trait CellMap {
    /// The range of the box `lo..hi` (finite).
    fn range(&self, lo: Vec3A, hi: Vec3A) -> [u16; 6];
}

/// [`cell_range`] in f64: any layout.
struct F64Map<'a>(&'a Layout);

impl CellMap for F64Map<'_> {
    #[inline]
    fn range(&self, lo: Vec3A, hi: Vec3A) -> [u16; 6] {
        let (a, b) = cell_range(self.0, &Aabb::new(lo, hi));
        [a[0], a[1], a[2], b[0], b[1], b[2]].map(|c| c as u16)
    }
}

impl CellMap for FastMap {
    #[inline]
    fn range(&self, lo: Vec3A, hi: Vec3A) -> [u16; 6] {
        FastMap::range(self, lo, hi)
    }
}

impl FastMap {
    fn new(l: &Layout) -> Option<Self> {
        let ok = (0..3).all(|a| (2f64.powi(-100)..=2f64.powi(100)).contains(&l.cell[a]));
        let rmax = l.res.iter().copied().max().unwrap_or(1) as f64;
        let margin = CELL_EPS + 8.0 * 2f64.powi(-24) * rmax;
        let v = |d: DVec3| F32x4::from_vec3a(d.as_vec3a());
        ok.then(|| Self {
            origin: v(l.origin),
            inv: v(l.inv_cell),
            top: F32x4::from_array([0, 1, 2, 0].map(|a| l.res[a].saturating_sub(1) as f32)),
            // Rounded up so the f32 margin is never below the bound.
            margin: F32x4::splat((margin * (1.0 + 1e-6)) as f32),
        })
    }

    /// Inclusive cell range of the box `lo..hi` (finite).
    #[inline]
    fn range(&self, lo: Vec3A, hi: Vec3A) -> [u16; 6] {
        // Lanes in [0, top] (finite inputs, bounded scale), so truncation is the floor.
        let cell = |p: Vec3A, m: F32x4| {
            ((F32x4::from_vec3a(p) - self.origin) * self.inv + m)
                .max(F32x4::splat(0.0))
                .min(self.top)
                .trunc_i32()
        };
        let (a, b) = (cell(lo, -self.margin), cell(hi, self.margin));
        [
            a[0] as u16,
            a[1] as u16,
            a[2] as u16,
            b[0] as u16,
            b[1] as u16,
            b[2] as u16,
        ]
    }
}

/// One bin of pass 1: `refs[..len]` are its references `triangle << 32 | cell` (one 8-byte
/// store each, see [`Bin::push`]; the cell counted from its fill slab's first, so pass 2
/// indexes its part of the offsets directly); the rest is room
/// kept across frames, so a frame writes each reference once without a capacity test per push
/// and nothing is zero-filled again.
///
/// Aligned to 128 bytes (the pair of cache lines x86 prefetches together): the bins of different
/// chunks sit side by side, and each push writes `len`; unaligned, those writes bounced a shared
/// line between the threads (2-thread pass 1 was slower than 1-thread).
#[derive(Clone, Debug, Default)]
#[repr(align(128))]
pub(super) struct Bin {
    refs: Vec<u64>,
    len: usize,
}

impl Bin {
    /// The references written this frame.
    pub(super) fn refs(&self) -> &[u64] {
        &self.refs[..self.len]
    }

    pub(super) fn capacity_bytes(&self) -> usize {
        self.refs.capacity() * std::mem::size_of::<u64>()
    }

    /// Makes room for `n` more references.
    #[inline(always)]
    fn reserve(&mut self, n: usize) {
        if self.len + n > self.refs.len() {
            self.grow(n);
        }
    }

    #[cold]
    fn grow(&mut self, n: usize) {
        let size = (self.len + n).max(2 * self.refs.len()).max(1024);
        self.refs.resize(size, 0);
    }

    /// Appends the reference of triangle `tri` to cell `cell`.
    #[inline(always)]
    fn push(&mut self, cell: u32, tri: u32) {
        self.reserve(1);
        self.refs[self.len] = (tri as u64) << 32 | cell as u64;
        self.len += 1;
    }

    /// Appends the cells of a range at most two cells wide along every axis without a branch:
    /// `c0` its first cell, `w` its width minus one along the inner, mid and outer axes (0 or
    /// 1), `stride` their strides. Corner `(ja, jb, jz)` is cell `c0 + ja·w₀·s₀ + jb·w₁·s₁ +
    /// jz·w₂·s₂`, written at position `ja·w₀ + jb·w₁·(1+w₀) + jz·w₂·(1+w₀)(1+w₁)`: a corner
    /// beyond a one-wide axis repeats an earlier one and lands on its slot with the same value,
    /// so all eight are written and the `(1+w₀)(1+w₁)(1+w₂)` distinct cells come out in
    /// ascending order.
    #[inline(always)]
    fn push_small(&mut self, c0: u32, w: [u32; 3], stride: [u32; 3], tri: u32) {
        self.reserve(8);
        let Some(out) = self.refs[self.len..].first_chunk_mut::<8>() else {
            return;
        };
        let d = [w[0] * stride[0], w[1] * stride[1], w[2] * stride[2]].map(u64::from);
        let base = (tri as u64) << 32 | c0 as u64;
        let p = [w[0], w[1] * (1 + w[0]), w[2] * (1 + w[0]) * (1 + w[1])];
        for j in 0..8usize {
            let (ja, jb, jz) = (j as u32 & 1, (j as u32 >> 1) & 1, j as u32 >> 2);
            let pos = (ja * p[0] + jb * p[1] + jz * p[2]) as usize;
            let (ja, jb, jz) = (ja as u64, jb as u64, jz as u64);
            // No carry into the triangle half: cells are below 2^32.
            out[pos & 7] = base + ja * d[0] + jb * d[1] + jz * d[2];
        }
        self.len += ((1 + w[0]) * (1 + w[1]) * (1 + w[2])) as usize;
    }
}

/// Pass 1 over the triangles `tris` (the first one has index `first`): each kept triangle
/// (degenerate ones — collinear or with a non-finite vertex, [`is_degenerate`] — are left out)
/// has its references `[cell, triangle]`, one per cell it overlaps, appended to
/// `bins[s]`, `s` the fill slab holding the cell (cells `cell_bounds[s]..cell_bounds[s + 1]`;
/// `plane_slab[z]` is the slab of outer plane `z`), in ascending triangle order. Returns
/// (triangles kept, the reference cap passed).
#[allow(clippy::too_many_arguments)]
fn bin_triangles<const O: usize, M: CellMap>(
    l: &Layout,
    map: &M,
    frame: &Frame,
    exact: bool,
    (first, tris): (usize, &[[u32; 3]]),
    (cell_bounds, plane_slab): (&[usize], &[u32]),
    bins: &mut [Bin],
    cap: usize,
) -> (usize, bool) {
    const _: () = assert!(MAX_RES as usize <= u16::MAX as usize + 1);
    const _: () = assert!(MAX_CELLS <= u32::MAX as usize);
    for b in bins.iter_mut() {
        b.len = 0;
    }
    let (a, b) = others(O);
    let (sa, sb) = (l.stride[a] as u32, l.stride[b] as u32);
    let so = l.stride[O];
    let mut kept = 0usize;
    // References of triangles past the 2×2×2 fast path, an upper bound (their boxes' cells).
    let mut big = 0usize;
    let pos = frame.positions();
    for (j, t) in tris.iter().enumerate() {
        // Every index is below the vertex count (a `Frame` invariant).
        let [p, q, w] = t.map(|v| pos[v as usize]);
        if is_degenerate(p, q, w) {
            continue;
        }
        let (lo, hi) = (p.min(q).min(w), p.max(q).max(w));
        let r = map.range(lo, hi);
        let i = (first + j) as u32;
        // The slabs of the range's first and last outer planes.
        let (Some(&s_lo), Some(&s_hi)) = (
            plane_slab.get(r[O] as usize),
            plane_slab.get(r[3 + O] as usize),
        ) else {
            // Unreachable: ranges are clamped to the grid, whose planes all have a slab.
            continue;
        };
        kept += 1;
        let (s_lo, s_hi) = (s_lo as usize, s_hi as usize);
        let w = [r[3 + a] - r[a], r[3 + b] - r[b], r[3 + O] - r[O]];
        if !exact && (w[0] | w[1] | w[2]) <= 1 {
            // At most 2×2×2 cells (most triangles at λ ≈ 2), one slab or two planes in two.
            let c0 = r[a] as usize * sa as usize + r[b] as usize * sb as usize + r[O] as usize * so;
            let st = [sa, sb, so as u32];
            if s_lo == s_hi {
                let c = c0 - cell_bounds[s_lo];
                bins[s_lo].push_small(c as u32, w.map(u32::from), st, i);
            } else {
                let w = [w[0] as u32, w[1] as u32, 0];
                let (c, d) = (c0 - cell_bounds[s_lo], c0 + so - cell_bounds[s_hi]);
                bins[s_lo].push_small(c as u32, w, st, i);
                bins[s_hi].push_small(d as u32, w, st, i);
            }
        } else {
            big += (w[0] as usize + 1) * (w[1] as usize + 1) * (w[2] as usize + 1);
            if big > cap {
                // Over the cap: the caller coarsens the grid and reruns pass 1.
                continue;
            }
            if s_lo == s_hi {
                let (bin, base) = (&mut bins[s_lo], cell_bounds[s_lo]);
                cells_of::<O>(l, frame, exact, i, &r, |c| bin.push((c - base) as u32, i));
            } else {
                // Cells come in ascending order, so the slab only moves forward.
                let mut s = s_lo;
                cells_of::<O>(l, frame, exact, i, &r, |c| {
                    while c >= cell_bounds[s + 1] {
                        s += 1;
                    }
                    bins[s].push((c - cell_bounds[s]) as u32, i);
                });
            }
        }
    }
    (kept, big > cap)
}

/// Tasks per thread in each parallel pass: more than one, so a thread that gets less of its
/// core (a shared machine, a busy sibling) hands the rest of its share to the others.
#[cfg(feature = "parallel")]
const TASKS_PER_THREAD: usize = 4;

/// Number of slabs the count and fill passes use.
fn slab_count(n: usize, outer_res: u32) -> usize {
    #[cfg(feature = "parallel")]
    {
        if n >= PAR_MIN_TRIS {
            let tasks = rayon::current_num_threads() * TASKS_PER_THREAD;
            return tasks.clamp(1, outer_res.max(1) as usize);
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
        let n = frame.positions().len();
        if n >= PAR_MIN_TRIS {
            let size = n.div_ceil(rayon::current_num_threads() * 2).max(4096);
            return frame
                .positions()
                .par_chunks(size)
                .map(chunk)
                .reduce(|| Aabb::EMPTY, Aabb::union);
        }
    }
    chunk(frame.positions())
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

/// One slab of the fill pass.
struct FillPart<'a> {
    /// The slab's outer coordinates `z0..z1`.
    outer: (u32, u32),
    /// The slab's references (`triangle << 32 | cell`, the cell counted from the slab's first),
    /// one list per chunk of pass 1.
    bins: Vec<&'a [u64]>,
    /// Index in `tri_ids` of the slab's first reference.
    base_ref: u32,
    /// `cell_start[c + 1]` for the slab's cells `c`.
    ends: &'a mut [u32],
    /// The slab's references.
    ids: &'a mut [u32],
    /// Occupancy rectangles of the outer-axis slices `z0..z1` (the slab's own).
    occ_outer: &'a mut [OccRect],
}

/// Widens `r`, the occupancy rectangle of a slice across axis `a`, by the cells `lo..=hi`
/// (natural axis coordinates).
#[inline(always)]
fn widen(r: &mut OccRect, a: usize, lo: &[u16; 3], hi: &[u16; 3]) {
    let (u, v) = ((a + 1) % 3, (a + 2) % 3);
    r[0] = r[0].min(lo[u]);
    r[1] = r[1].max(hi[u]);
    r[2] = r[2].min(lo[v]);
    r[3] = r[3].max(hi[v]);
}

/// Pass 2 for one slab (counting sort of its references by cell): count per cell into `ends`,
/// exclusive prefix sum (so `ends[c]` is cell `c`'s slab-local start) walking the slab's cells
/// in index order with their coordinates to record which are non-empty ([`OccRect`]s: its own
/// outer slices, and the slab's part of the mid- and inner-axis slices, returned), scatter each
/// reference to its cell's next slot (chunks in order, so every list ascends; afterwards
/// `ends[c]` is the local end of cell `c`), then the offsets made global.
fn fill_slab(l: &Layout, p: FillPart) -> (Vec<OccRect>, Vec<OccRect>) {
    let (ends, ids) = (p.ends, p.ids);
    ends.fill(0);
    for &b in &p.bins {
        for &r in b {
            ends[r as u32 as usize] += 1;
        }
    }
    let o = l.outer;
    let (m, i) = l.mid_inner();
    let (rm, ri) = (l.res[m] as usize, l.res[i] as usize);
    let (mut occ_m, mut occ_i) = (vec![OCC_EMPTY; rm], vec![OCC_EMPTY; ri]);
    let mut sum = 0u32;
    let mut rows = ends.chunks_exact_mut(ri.max(1));
    for (z, occ_z) in (p.outer.0..p.outer.1).zip(p.occ_outer.iter_mut()) {
        for (y, occ_y) in occ_m.iter_mut().enumerate() {
            let Some(row) = rows.next() else {
                break;
            };
            let mut pt = [0u16; 3];
            (pt[o], pt[m]) = (z as u16, y as u16);
            let (mut first, mut last) = (usize::MAX, 0);
            for (x, (e, occ_x)) in row.iter_mut().zip(occ_i.iter_mut()).enumerate() {
                let c = *e;
                if c != 0 {
                    (first, last) = (first.min(x), x);
                    pt[i] = x as u16;
                    widen(occ_x, i, &pt, &pt);
                }
                (*e, sum) = (sum, sum + c);
            }
            if first != usize::MAX {
                let (mut lo, mut hi) = (pt, pt);
                (lo[i], hi[i]) = (first as u16, last as u16);
                widen(occ_z, o, &lo, &hi);
                widen(occ_y, m, &lo, &hi);
            }
        }
    }
    for &b in &p.bins {
        for &r in b {
            let e = &mut ends[r as u32 as usize];
            ids[*e as usize] = (r >> 32) as u32;
            *e += 1;
        }
    }
    for e in ends.iter_mut() {
        *e += p.base_ref;
    }
    (occ_m, occ_i)
}

/// Number of triangle chunks of pass 1.
fn chunk_count(n: usize) -> usize {
    #[cfg(feature = "parallel")]
    {
        if n >= PAR_MIN_TRIS {
            return (rayon::current_num_threads() * TASKS_PER_THREAD).max(1);
        }
    }
    let _ = n;
    1
}

impl Grid {
    /// Rebuilds the grid for `frame`, reusing every buffer. Two parallel passes:
    /// 1. per chunk of triangles: each triangle's cell range and its references
    ///    `[cell, triangle]`, binned by fill slab (one slab of outer cells per thread);
    /// 2. per slab: a counting sort of its bins into its part of `tri_ids` and `cell_start`.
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
            g.occ.iter_mut().for_each(Vec::clear);
            g.tri_count = frame.len();
            g.stats()
        };
        if frame.is_empty() || !bounds.is_valid() {
            return Ok(empty(self));
        }
        // N in the resolution formula: all triangles of the frame (degenerate ones are found in
        // the same pass that needs the layout).
        let exact = self.config.exact_overlap;
        let n = frame.len();
        let chunks = chunk_count(n);
        let size = n.div_ceil(chunks);
        let (mut lambda, mut fixed) = (self.config.lambda as f64, self.config.fixed_res);
        // Pass 1 with a reference cap: triangles past the 2×2×2 path may add at most
        // `REFS_PER_TRIANGLE` per triangle of their chunk plus `REFS_PER_CELL` per cell; past it (many
        // large or coincident triangles: O(N²) references otherwise) the grid is coarsened
        // 8-fold and pass 1 runs again, so memory stays O(N) and every cell list stays exact.
        let (l, slabs, slab_bounds, cell_bounds, done) = loop {
            let l = layout_for(&bounds, n, lambda, fixed);
            let so = l.stride[l.outer];
            let fast = FastMap::new(&l);
            let cells = l.cells();
            // A resolution the caller fixed is kept while the budget allows it.
            let standard = REFS_PER_TRIANGLE * size + REFS_PER_CELL * cells / chunks;
            let cap = match fixed {
                Some(_) => (crate::budget::max_memory() as usize / 16 / chunks).max(standard),
                None => standard,
            };
            let per_chunk = (cap + 8 * size) as u64 * 8;
            crate::budget::check(
                || format!("the grid of {n} triangles ({} cells)", cells),
                per_chunk * chunks as u64 + cells as u64 * 4,
            )?;
            // Slabs of the fill pass: outer coordinates `slab_bounds[s]..slab_bounds[s + 1]`,
            // cells `cell_bounds[s]..cell_bounds[s + 1]`.
            let outer_res = l.res[l.outer];
            let slabs = slab_count(n, outer_res);
            let slab_bounds: Vec<u32> = (0..=slabs)
                .map(|s| (outer_res as usize * s / slabs) as u32)
                .collect();
            let cell_bounds: Vec<usize> = slab_bounds.iter().map(|&z| z as usize * so).collect();
            let plane_slab: Vec<u32> = (0..slabs)
                .flat_map(|s| (slab_bounds[s]..slab_bounds[s + 1]).map(move |_| s as u32))
                .collect();

            // Pass 1: per-(chunk, slab) references.
            self.bins.resize_with(chunks * slabs, Bin::default);
            let parts: Vec<_> = frame
                .triangles()
                .chunks(size)
                .zip(self.bins.chunks_mut(slabs))
                .enumerate()
                .map(|(j, (t, b))| ((j * size, t), b))
                .collect();
            let cb = (&cell_bounds[..], &plane_slab[..]);
            let done = run(parts, |(t, b)| {
                let slow = F64Map(&l);
                match (l.outer, &fast) {
                    (0, Some(f)) => bin_triangles::<0, _>(&l, f, frame, exact, t, cb, b, cap),
                    (1, Some(f)) => bin_triangles::<1, _>(&l, f, frame, exact, t, cb, b, cap),
                    (_, Some(f)) => bin_triangles::<2, _>(&l, f, frame, exact, t, cb, b, cap),
                    (0, None) => bin_triangles::<0, _>(&l, &slow, frame, exact, t, cb, b, cap),
                    (1, None) => bin_triangles::<1, _>(&l, &slow, frame, exact, t, cb, b, cap),
                    (_, None) => bin_triangles::<2, _>(&l, &slow, frame, exact, t, cb, b, cap),
                }
            });
            if done.iter().any(|d| d.1) && cells > 1 {
                lambda /= 8.0;
                fixed = None;
                continue;
            }
            break (l, slabs, slab_bounds, cell_bounds, done);
        };
        if done.iter().map(|d| d.0).sum::<usize>() == 0 {
            return Ok(empty(self));
        }
        let chunks = done.len();
        let bins = &self.bins[..chunks * slabs];
        let totals: Vec<usize> = (0..slabs)
            .map(|s| (0..chunks).map(|j| bins[j * slabs + s].len).sum())
            .collect();
        let total: usize = totals.iter().sum();
        if total > u32::MAX as usize {
            return Err(Error::InvalidScene(format!(
                "{total} cell references exceed the grid's u32 offsets"
            )));
        }

        self.fill_pass(&l, (&slab_bounds, &cell_bounds), &totals, chunks);
        self.layout = l;
        self.tri_count = n;
        Ok(self.stats())
    }

    /// Pass 2 of [`Grid::rebuild`]: per slab (`slab_bounds` in outer cells, `cell_bounds` in
    /// cells), a counting sort of its `totals[s]` references, binned by `chunks` chunks, into
    /// its own part of `tri_ids` and `cell_start`; then the slices' occupancy rectangles.
    fn fill_pass(
        &mut self,
        l: &Layout,
        (slab_bounds, cell_bounds): (&[u32], &[usize]),
        totals: &[usize],
        chunks: usize,
    ) {
        let (cells, slabs) = (l.cells(), totals.len());
        let total: usize = totals.iter().sum();
        let bins = &self.bins[..chunks * slabs];
        self.tri_ids.resize(total, 0);
        self.cell_start.resize(cells + 1, 0);
        self.cell_start[0] = 0;
        for (a, occ) in self.occ.iter_mut().enumerate() {
            occ.clear();
            occ.resize(l.res[a] as usize, OCC_EMPTY);
        }
        let mut parts: Vec<FillPart> = Vec::with_capacity(slabs);
        let mut ends = &mut self.cell_start[1..];
        let mut ids = &mut self.tri_ids[..];
        let mut occ_outer = &mut self.occ[l.outer][..];
        let mut base_ref = 0u32;
        for (s, &t) in totals.iter().enumerate() {
            let (eh, et) = ends.split_at_mut(cell_bounds[s + 1] - cell_bounds[s]);
            let (ih, it) = ids.split_at_mut(t);
            let (z0, z1) = (slab_bounds[s], slab_bounds[s + 1]);
            let (oh, ot) = occ_outer.split_at_mut((z1 - z0) as usize);
            parts.push(FillPart {
                outer: (z0, z1),
                bins: (0..chunks).map(|j| bins[j * slabs + s].refs()).collect(),
                base_ref,
                ends: eh,
                ids: ih,
                occ_outer: oh,
            });
            (ends, ids, occ_outer) = (et, it, ot);
            base_ref += t as u32;
        }
        let partial = run(parts, |p| fill_slab(l, p));
        // The mid- and inner-axis slices span every slab: the union of the slabs' parts.
        let (m, i) = l.mid_inner();
        for (pm, pi) in partial {
            for (axis, part) in [(m, pm), (i, pi)] {
                for (r, q) in self.occ[axis].iter_mut().zip(part) {
                    *r = [
                        r[0].min(q[0]),
                        r[1].max(q[1]),
                        r[2].min(q[2]),
                        r[3].max(q[3]),
                    ];
                }
            }
        }
    }

    fn stats(&self) -> UpdateStats {
        UpdateStats {
            memory_bytes: self.capacity_bytes(),
            nodes: self.layout.cells(),
            refs: self.tri_ids.len(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::procedural::Rng;

    /// The resolution formula: ≈ λN cells with equal cell edges, the square root over two live
    /// axes for flat scenes, one cell for empty or degenerate input, and never past the budget.
    #[test]
    fn resolution_formula() {
        // A cube: ≈ λN cells, equal axes.
        let r = resolution(DVec3::splat(2.0), 1000, 8.0);
        assert_eq!(r, [20, 20, 20]);
        let r = resolution(DVec3::new(1.0, 2.0, 4.0), 1000, 1.0);
        assert_eq!(r, [5, 10, 20]);
        // Flat: the square root over the two live axes.
        let r = resolution(DVec3::new(4.0, 1.0, 0.0), 100, 4.0);
        assert_eq!(r, [40, 10, 1]);
        // Empty and degenerate inputs.
        assert_eq!(resolution(DVec3::ZERO, 10, 4.0), [1, 1, 1]);
        assert_eq!(resolution(DVec3::ONE, 0, 4.0), [1, 1, 1]);
        assert_eq!(resolution(DVec3::ONE, 10, f64::NAN), [1, 1, 1]);
        // Huge counts stay within the cell budget.
        let r = resolution(DVec3::new(1.0, 1e-3, 1.0), 4_000_000, 1000.0);
        assert!(r.iter().map(|&x| x as usize).product::<usize>() <= MAX_CELLS);
    }

    /// The f32 cell mapping contains the f64 one (both widened by `CELL_EPS`) for boxes anywhere
    /// in the grid, on cell boundaries, far from the origin and at the largest resolution; it is
    /// refused for cell sizes it cannot handle.
    #[test]
    fn fast_cell_ranges_contain_f64_ranges() {
        let mut rng = Rng::new(7);
        let cases = [
            (Vec3A::ZERO, Vec3A::new(1.0, 2.0, 3.0), None),
            (Vec3A::splat(1e6), Vec3A::new(3.0, 1.0, 2.0), None),
            (Vec3A::new(-5e4, 2e3, -7.0), Vec3A::splat(0.01), None),
            // One axis at the largest resolution: the margin's 2⁻²⁴·R term is largest here.
            (
                Vec3A::splat(-1.0),
                Vec3A::new(4096.0, 1.0, 1.0),
                Some([4096, 1, 1]),
            ),
            (
                Vec3A::splat(3e5),
                Vec3A::new(1.0, 4096.0, 2.0),
                Some([3, 4096, 5]),
            ),
        ];
        for (origin, extent, fixed) in cases {
            let b = Aabb::new(origin, origin + extent);
            let l = layout_for(&b, 20_000, DEFAULT_LAMBDA as f64, fixed);
            let m = FastMap::new(&l).expect("ordinary cell sizes take the f32 path");
            let (mut wider, mut n) = (0usize, 0usize);
            for k in 0..20_000 {
                let mut p = || {
                    let f = Vec3A::new(rng.f32(), rng.f32(), rng.f32());
                    let mut v = origin + f * extent;
                    if k % 3 == 0 {
                        // Snap to a cell boundary plane: the margin decides these.
                        let g = l.grid_point(v.as_dvec3()).round();
                        v = (l.origin + g * l.cell).as_vec3a().clamp(b.min, b.max);
                    }
                    v
                };
                let (a, c) = (p(), p());
                let (lo, hi) = (a.min(c), a.max(c));
                let (dl, dh) = cell_range(&l, &Aabb::new(lo, hi));
                let r = m.range(lo, hi);
                for ax in 0..3 {
                    assert!(
                        r[ax] as u32 <= dl[ax] && r[3 + ax] as u32 >= dh[ax],
                        "axis {ax}: f32 {r:?} vs f64 {dl:?}..{dh:?} for {lo}..{hi} (res {:?})",
                        l.res
                    );
                    wider +=
                        (r[ax] as u32 != dl[ax]) as usize + (r[3 + ax] as u32 != dh[ax]) as usize;
                    n += 2;
                }
            }
            // The extra margin is tiny: it widens a range only for boxes within it of a plane.
            assert!(wider * 20 < n, "{wider} of {n} bounds widened");
        }
        let tiny = Aabb::new(Vec3A::ZERO, Vec3A::splat(1e-35));
        assert!(FastMap::new(&layout_for(&tiny, 10, 2.0, None)).is_none());
    }

    /// The branchless 2×2×2 path writes exactly the cells of the general loop, in the same
    /// order, for every width pattern and outer axis, and nothing past them.
    #[test]
    fn small_ranges_push_the_cells_of_the_general_loop() {
        fn check<const O: usize>(stride: [usize; 3]) {
            let (a, b) = others(O);
            for w in 0..8u16 {
                let mut r = [1u16, 2, 3, 1, 2, 3];
                r[3 + a] += w & 1;
                r[3 + b] += (w >> 1) & 1;
                r[3 + O] += w >> 2;
                let mut want = Vec::new();
                box_cells::<O>(&stride, &r, |c| want.push(7u64 << 32 | c as u64));
                let mut bin = Bin::default();
                bin.push(u32::MAX, 0);
                let c0 = (r[a] as usize * stride[a]
                    + r[b] as usize * stride[b]
                    + r[O] as usize * stride[O]) as u32;
                let wd = [r[3 + a] - r[a], r[3 + b] - r[b], r[3 + O] - r[O]];
                let st = [stride[a], stride[b], stride[O]].map(|s| s as u32);
                bin.push_small(c0, wd.map(u32::from), st, 7);
                assert_eq!(bin.refs()[0], u32::MAX as u64);
                assert_eq!(&bin.refs()[1..], &want[..], "outer {O}, widths {wd:?}");
            }
        }
        // Strides of 5×6×7 grids with each axis outer.
        check::<0>([42, 1, 6]);
        check::<1>([1, 35, 5]);
        check::<2>([1, 5, 30]);
    }
}

#[cfg(test)]
mod occupancy_tests {
    use crate::accel::grid::{Grid, OCC_EMPTY};
    use crate::accel::Accel;
    use crate::scene::procedural::Procedural;

    /// Every slice's occupancy rectangle is exactly the bounding rectangle of its non-empty
    /// cells (empty slices: [`OCC_EMPTY`]), on one thread and on several.
    #[test]
    fn occupancy_is_the_bounding_rectangle_of_non_empty_cells() {
        for p in [Procedural::Twister, Procedural::Wave, Procedural::Marbles] {
            let scene = p.build(20_000, 3).expect("scene");
            let mut frame = scene.frame();
            scene.evaluate(scene.frame_time(5), &mut frame);
            for threads in [1, 3] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .expect("pool");
                let mut g = Grid::default();
                pool.install(|| g.update(&frame)).expect("build");
                let res = g.layout.res;
                let mut want: [Vec<[u16; 4]>; 3] =
                    std::array::from_fn(|a| vec![OCC_EMPTY; res[a] as usize]);
                for z in 0..res[2] {
                    for y in 0..res[1] {
                        for x in 0..res[0] {
                            let c = [x, y, z];
                            if g.cell(c).is_empty() {
                                continue;
                            }
                            for (a, w) in want.iter_mut().enumerate() {
                                let (u, v) = ((a + 1) % 3, (a + 2) % 3);
                                let r = &mut w[c[a] as usize];
                                let (cu, cv) = (c[u] as u16, c[v] as u16);
                                *r = [r[0].min(cu), r[1].max(cu), r[2].min(cv), r[3].max(cv)];
                            }
                        }
                    }
                }
                assert_eq!(g.occ, want, "{p:?} on {threads} threads");
                // Informative: some slice's non-empty cells do not span the whole slice.
                let smaller = (0..3).any(|a| {
                    let (u, v) = ((a + 1) % 3, (a + 2) % 3);
                    let full = [0, res[u] as u16 - 1, 0, res[v] as u16 - 1];
                    want[a].iter().any(|r| *r != full)
                });
                assert!(smaller, "{p:?}");
            }
        }
    }
}
