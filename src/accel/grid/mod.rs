//! Uniform grid rebuilt from scratch every frame, traversed per ray with the 3D-DDA of
//! Amanatides & Woo ("A Fast Voxel Traversal Algorithm for Ray Tracing", Eurographics 1987) or per
//! packet with the coherent grid traversal of Wald, Ize, Kensler, Knoll & Parker ("Ray Tracing
//! Animated Scenes using Coherent Grid Traversal", SIGGRAPH 2006).
//!
//! **Resolution** (Wald et al. 2006 / Cleary & Wyvill): `R_i = d_i · ∛(λN / V)` over the
//! non-degenerate axes of the scene box (`d_i` its extents, `V` their product, `N` the
//! frame's triangles, the scene box that of its finite vertices), clamped to `1..=MAX_RES` and to [`MAX_CELLS`] cells in all. λ is
//! [`GridConfig::lambda`] (default [`DEFAULT_LAMBDA`], measured with `benches/grid.rs`).
//!
//! **Layout**: CSR, `cell_start[c]..cell_start[c+1]` indexes `tri_ids`; within a cell triangle ids
//! ascend, whatever the number of build threads. The outermost index axis is the one of largest
//! resolution, so the build splits it into slabs, one per thread, without atomics.
//!
//! **Exactness**: cell arithmetic is done in grid coordinates `g = (p − origin) / cell`,
//! relative to the grid origin, so cell indices stay stable far from the world origin: in f64
//! for traversal, in f32 lanes for insertion with a margin that provably covers the f32 rounding
//! (`build::FastMap`; f64 when the scale is extreme). A triangle goes into every cell its box
//! touches, widened by at least [`CELL_EPS`] of a cell (so boundary triangles land on both sides), and both traversals visit every cell the ray
//! (or the packet's frustum) touches, widened by the same margin. Hits use the watertight f32
//! kernel, and a hit ends traversal only when it lies before the exit of the current cell (DDA) or
//! before the next slice (CGT); so results equal the f64 reference up to the kernel's rounding.
//!
//! * `build.rs`: the per-frame rebuild (resolution, cell ranges, the two parallel passes, the
//!   slices' occupancy rectangles);
//! * `traverse.rs`: the 3D-DDA, one ray at a time;
//! * `frustum.rs`: CGT packets: their rays in groups of four, tiles and ray quadruples as
//!   packets, and the frustum culling tests;
//! * `packet_walk.rs`: the walk of one CGT packet, phase by phase;
//! * `kernel.rs`: [`GridKernel`], the grid with another ray/triangle kernel (an inexact knob).

mod build;
mod frustum;
mod kernel;
mod packet_walk;
mod traverse;

pub use kernel::GridKernel;

use super::{Accel, Counters, Hit4, Scratch, TileRays, UpdateStats};
use crate::error::{Error, Result};
use crate::math::{Hit, Ray};
use crate::scene::Frame;
use crate::simd::Ray4;
use build::DEFAULT_LAMBDA;
use glam::DVec3;

/// Margin, in cells, by which triangle boxes are widened at insertion and ray footprints at
/// traversal: far above the f64 rounding of the cell arithmetic, far below a cell.
pub(crate) const CELL_EPS: f64 = 1e-4;

/// The rectangle `[u_lo, u_hi, v_lo, v_hi]` (inclusive cell coordinates, `u = (a + 1) % 3`,
/// `v = (a + 2) % 3`) of the non-empty cells of one slice across axis `a`; [`OCC_EMPTY`] when
/// the slice has none. CGT packets visit only the part of their rectangle inside it.
pub(crate) type OccRect = [u16; 4];
/// The occupancy of a slice without triangles.
pub(crate) const OCC_EMPTY: OccRect = [u16::MAX, 0, u16::MAX, 0];

/// `clamp(floor(x), 0, top)` for an integer `top ≥ 0` (0 for NaN): clamping first makes the
/// truncating cast a floor, avoiding the library `floor` call on targets without SSE4.1
/// (measured with callgrind: `floor` was 20% of the rebuild's instructions).
#[inline]
pub(crate) fn cell_floor(x: f64, top: f64) -> u32 {
    // `max` first: NaN becomes 0 (IEEE maxNum), and no `clamp` assertion on the bounds.
    x.max(0.0).min(top) as u32
}

/// How rays walk the grid.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Traversal {
    /// Amanatides–Woo 3D-DDA, one ray at a time.
    Dda,
    /// Coherent grid traversal of `packet × packet` rays (2, 4, 8 or 16), slice by slice.
    /// Coherent grid traversal of `packet × packet` ray packets (2, 4, 8 or 16).
    Cgt {
        /// Rays per packet side.
        packet: u32,
    },
}

/// Build and traversal knobs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridConfig {
    /// Cells per triangle (λ in the resolution formula).
    pub lambda: f32,
    /// Exact triangle–box overlap (Akenine-Möller 2001) instead of box–box overlap at insertion.
    pub exact_overlap: bool,
    /// Per-ray DDA or CGT packets for [`Accel::trace_tile`].
    pub traversal: Traversal,
    /// Frustum culling of triangles before the packet's rays are tested (CGT).
    pub frustum_cull: bool,
    /// Cells per axis forced instead of the resolution formula (each clamped to `1..=MAX_RES`;
    /// tests and experiments).
    pub fixed_res: Option<[u32; 3]>,
    /// Mailboxing (skip a triangle already tested by this ray or packet); off only to measure it.
    pub mailbox: bool,
}

impl Default for GridConfig {
    fn default() -> Self {
        Self {
            lambda: DEFAULT_LAMBDA,
            exact_overlap: false,
            // 16×16: with per-group slope culling the tests per ray do not grow with the packet,
            // and the per-triangle and per-slice work is shared by 256 rays; at 1024² it beat
            // 8×8 on every scene measured, 8×8 only at 256² (docs/experiments.md#cgt-packet-size).
            traversal: Traversal::Cgt { packet: 16 },
            frustum_cull: true,
            fixed_res: None,
            mailbox: true,
        }
    }
}

/// Grid geometry of one frame, in f64: `g = (p − origin) · inv_cell`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Layout {
    pub origin: DVec3,
    pub cell: DVec3,
    pub inv_cell: DVec3,
    pub res: [u32; 3],
    pub stride: [usize; 3],
    /// The outermost index axis (largest stride).
    pub outer: usize,
}

impl Layout {
    const EMPTY: Layout = Layout {
        origin: DVec3::ZERO,
        cell: DVec3::ONE,
        inv_cell: DVec3::ONE,
        res: [0; 3],
        stride: [0; 3],
        outer: 0,
    };

    /// Number of cells.
    #[inline]
    pub(crate) fn cells(&self) -> usize {
        self.res.iter().map(|&r| r as usize).product()
    }

    /// Flat index of cell `c`.
    #[inline]
    pub(crate) fn index(&self, c: [u32; 3]) -> usize {
        c[0] as usize * self.stride[0]
            + c[1] as usize * self.stride[1]
            + c[2] as usize * self.stride[2]
    }

    /// The two axes other than [`Layout::outer`] as `(mid, inner)`: larger stride first (the
    /// inner axis has stride 1).
    #[inline]
    pub(crate) fn mid_inner(&self) -> (usize, usize) {
        let (a, b) = build::others(self.outer);
        if self.stride[a] > self.stride[b] {
            (a, b)
        } else {
            (b, a)
        }
    }

    /// Grid coordinates of a world point.
    #[inline]
    pub(crate) fn grid_point(&self, p: DVec3) -> DVec3 {
        (p - self.origin) * self.inv_cell
    }
}

/// A uniform grid over the triangles of one frame, rebuilt by every [`Accel::update`].
#[derive(Clone, Debug)]
pub struct Grid {
    config: GridConfig,
    layout: Layout,
    /// CSR offsets, `cells + 1` entries.
    cell_start: Vec<u32>,
    /// Triangle ids of all cells, concatenated.
    tri_ids: Vec<u32>,
    /// Per axis, per slice across it, the rectangle of its non-empty cells.
    occ: [Vec<OccRect>; 3],
    /// Per (chunk, fill slab) of the build, the chunk's references `[cell, triangle]` to the slab.
    bins: Vec<build::Bin>,
    /// Triangles of the frame the grid was built for.
    tri_count: usize,
}

impl Default for Grid {
    fn default() -> Self {
        Self::new(GridConfig::default())
    }
}

impl Grid {
    /// An empty grid with `config`; call [`Accel::update`] before tracing.
    pub fn new(config: GridConfig) -> Self {
        Self {
            config,
            layout: Layout::EMPTY,
            cell_start: vec![0],
            tri_ids: Vec::new(),
            occ: Default::default(),
            bins: Vec::new(),
            tri_count: 0,
        }
    }

    /// A grid traversed per ray with the 3D-DDA.
    pub fn dda() -> Self {
        Self::new(GridConfig {
            traversal: Traversal::Dda,
            ..GridConfig::default()
        })
    }

    /// A grid traversed with CGT packets of `packet × packet` rays (2, 4, 8 or 16).
    pub fn cgt(packet: u32) -> Result<Self> {
        if !matches!(packet, 2 | 4 | 8 | 16) {
            return Err(Error::arg(
                "packet",
                format!("{packet} is not one of 2, 4, 8, 16"),
            ));
        }
        Ok(Self::new(GridConfig {
            traversal: Traversal::Cgt { packet },
            ..GridConfig::default()
        }))
    }

    /// The knobs.
    pub fn config(&self) -> &GridConfig {
        &self.config
    }

    /// Changes the knobs; build knobs take effect at the next update.
    pub fn set_config(&mut self, config: GridConfig) -> Result<()> {
        if !(config.lambda.is_finite() && config.lambda > 0.0 && config.lambda <= 1024.0) {
            return Err(Error::arg(
                "lambda",
                format!("{} is outside (0, 1024]", config.lambda),
            ));
        }
        if let Traversal::Cgt { packet } = config.traversal {
            if !matches!(packet, 2 | 4 | 8 | 16) {
                return Err(Error::arg(
                    "packet",
                    format!("{packet} is not one of 2, 4, 8, 16"),
                ));
            }
        }
        self.config = config;
        Ok(())
    }

    /// Cells per axis (`[0, 0, 0]` for an empty grid).
    pub fn resolution(&self) -> [u32; 3] {
        self.layout.res
    }

    /// The CSR offsets (`cells + 1` entries).
    pub fn cell_starts(&self) -> &[u32] {
        &self.cell_start
    }

    /// The concatenated triangle ids of all cells.
    pub fn cell_triangles(&self) -> &[u32] {
        &self.tri_ids
    }

    /// Triangle ids in cell `(x, y, z)` (empty outside the grid).
    pub fn cell(&self, c: [u32; 3]) -> &[u32] {
        if (0..3).any(|a| c[a] >= self.layout.res[a]) {
            return &[];
        }
        let i = self.layout.index(c);
        &self.tri_ids[self.cell_start[i] as usize..self.cell_start[i + 1] as usize]
    }

    /// Bytes of heap capacity held (stops growing once frame sizes are stable).
    pub fn capacity_bytes(&self) -> usize {
        self.cell_start.capacity() * 4
            + self.tri_ids.capacity() * 4
            + self
                .bins
                .iter()
                .map(build::Bin::capacity_bytes)
                .sum::<usize>()
            + self.occ.iter().map(|c| c.capacity() * 8).sum::<usize>()
    }

    #[inline]
    fn cell_tris(&self, idx: usize) -> &[u32] {
        &self.tri_ids[self.cell_start[idx] as usize..self.cell_start[idx + 1] as usize]
    }

    #[inline]
    fn is_empty(&self) -> bool {
        self.layout.res[0] == 0
    }
}

/// Per-thread state of grid traversal: the mailbox (one generation stamp per ray or packet), the
/// packet's ray buffers and the counters.
#[derive(Clone, Debug, Default)]
pub struct GridScratch {
    counters: Counters,
    mailbox: Vec<u32>,
    stamp: u32,
    packet: frustum::PacketBuf,
}

impl GridScratch {
    /// A fresh stamp for a ray or packet, with the mailbox sized for `tris` triangles.
    #[inline]
    fn next_stamp(&mut self, tris: usize) -> u32 {
        if self.mailbox.len() < tris {
            self.mailbox.resize(tris, 0);
        }
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.mailbox.fill(0);
            self.stamp = 1;
        }
        self.stamp
    }
}

impl Scratch for GridScratch {
    fn counters(&self) -> &Counters {
        &self.counters
    }
    fn counters_mut(&mut self) -> &mut Counters {
        &mut self.counters
    }
}

impl Accel for Grid {
    type Scratch = GridScratch;

    fn name(&self) -> String {
        let overlap = if self.config.exact_overlap {
            "-exact"
        } else {
            ""
        };
        match self.config.traversal {
            Traversal::Dda => {
                let mb = if self.config.mailbox {
                    ""
                } else {
                    "-nomailbox"
                };
                format!("grid{overlap}{mb}")
            }
            Traversal::Cgt { packet } => {
                let cull = if self.config.frustum_cull {
                    ""
                } else {
                    "-nocull"
                };
                let p = if packet == 16 {
                    String::new()
                } else {
                    packet.to_string()
                };
                format!("grid-cgt{p}{overlap}{cull}")
            }
        }
    }

    fn update(&mut self, frame: &Frame) -> Result<UpdateStats> {
        self.rebuild(frame)
    }

    fn intersect(&self, frame: &Frame, ray: &Ray, s: &mut GridScratch) -> Option<Hit> {
        debug_assert_eq!(frame.len(), self.tri_count, "trace the updated frame");
        traverse::intersect_dda(self, frame, ray, s)
    }

    fn intersect4(&self, frame: &Frame, rays: &Ray4, s: &mut GridScratch) -> Hit4 {
        let mut out: Hit4 = [None; 4];
        debug_assert_eq!(frame.len(), self.tri_count, "trace the updated frame");
        let lanes: [Ray; 4] = std::array::from_fn(|i| {
            let r = rays.lane(i);
            if rays.is_active(i) {
                r
            } else {
                // An inactive lane never hits: an invalid ray.
                Ray {
                    dir: glam::Vec3A::ZERO,
                    ..r
                }
            }
        });
        frustum::trace_rays(self, frame, &lanes, &mut out, s);
        out
    }

    fn trace_tile(
        &self,
        frame: &Frame,
        tile: &TileRays,
        out: &mut [Option<Hit>],
        s: &mut GridScratch,
    ) {
        debug_assert_eq!(frame.len(), self.tri_count, "trace the updated frame");
        match self.config.traversal {
            Traversal::Dda => {
                for (i, o) in out.iter_mut().enumerate() {
                    *o = traverse::intersect_dda(self, frame, &tile.ray(i), s);
                }
            }
            Traversal::Cgt { packet } => frustum::trace_tile(self, frame, tile, packet, out, s),
        }
    }
}
