//! Acceleration structures behind one contract, [`Accel`].
//!
//! Every structure reads the caller's [`Frame`] at trace time (one vertex buffer serves all of
//! them), keeps its mutable per-ray state in a per-thread [`Accel::Scratch`], and returns the
//! same closest hits as the f64 [`Reference`] (tie rule: [`Hit::closer_than`]).

mod brute;
pub(crate) mod bvh;
#[cfg(feature = "obvhs")]
mod bvh_obvhs;
mod counters;
#[cfg(feature = "embree")]
mod embree;
#[cfg(feature = "embree")]
mod embree_inst;
pub(crate) mod grid;
pub(crate) mod kdtree;
mod kind;
mod lerp;
mod reference;
mod reference_index;
pub(crate) mod spacetime;
pub(crate) mod twolevel;

pub use brute::{BruteF32, Kernel};
pub use bvh::{Bvh, BvhAccel, BvhMode};
#[cfg(feature = "obvhs")]
pub use bvh_obvhs::{ObvhsBvh, ObvhsMode};
pub use counters::{Counters, Scratch};
#[cfg(feature = "embree")]
pub use embree::{EmbreeAccel, EmbreeBuild, EmbreePacket};
#[cfg(feature = "embree")]
pub use embree_inst::EmbreeInstanced;
pub use grid::{Grid, GridConfig, GridKernel, GridScratch, Traversal};
pub use kdtree::{
    BoxPrims, KdBuildScratch, KdBuildStats, KdMode, KdParams, KdPrimitives, KdTree, KdTreeAccel,
    TriangleBoxPrims, TrianglePrims,
};
pub use kind::{AccelKind, AccelVisitor, SPACETIME_COARSE_SAMPLES};
pub use lerp::{KeyLerp, LERP_KEY_STEP};
pub use reference::{RefHit, Reference};
pub(crate) use reference_index::ReferenceIndex;
pub use spacetime::{ClusterParams, PerFrameBoxKd, SpaceTimeKd, SpaceTimeParams};
pub use twolevel::{BottomKind, Plan, TwoLevel, UpdateSplit};

use crate::error::Result;
use crate::math::{Hit, Ray};
use crate::scene::Frame;
use crate::simd::Ray4;
use glam::Vec3A;

/// Adds to a traversal counter when the `stats` feature is on; compiles to nothing otherwise.
macro_rules! count {
    ($s:expr, $field:ident += $n:expr) => {{
        #[cfg(feature = "stats")]
        {
            $crate::accel::Scratch::counters_mut($s).$field += ($n) as u64;
        }
        #[cfg(not(feature = "stats"))]
        {
            let _ = &$s;
        }
    }};
}
pub(crate) use count;

/// What an update did: sizes worth reporting.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UpdateStats {
    /// Bytes held by the structure after the update.
    pub memory_bytes: usize,
    /// Nodes or cells.
    pub nodes: usize,
    /// Triangle references stored (a triangle may be referenced from several cells or leaves).
    pub refs: usize,
}

/// Four closest hits, one per lane of a [`Ray4`].
pub type Hit4 = [Option<Hit>; 4];

/// Rays of one tile that share an origin (camera rays, or shadow rays towards a point light),
/// row-major, `width` rays per row: what frustum methods need and plain methods can ignore.
#[derive(Clone, Copy, Debug)]
pub struct TileRays<'a> {
    /// The rays' common origin.
    pub origin: Vec3A,
    /// Directions, row-major, `width` per row (need not be normalised).
    pub dirs: &'a [Vec3A],
    /// Rays per row.
    pub width: u32,
    /// The far end of every ray's range (`t_min` is 0).
    pub t_max: f32,
}

impl TileRays<'_> {
    /// Rows of the tile.
    pub fn height(&self) -> u32 {
        (self.dirs.len() as u32)
            .checked_div(self.width)
            .unwrap_or(0)
    }
    /// Ray `i` of the tile.
    #[inline]
    pub fn ray(&self, i: usize) -> Ray {
        Ray::new(self.origin, self.dirs[i]).with_range(0.0, self.t_max)
    }
}

/// The contract of every acceleration structure.
///
/// **Lifecycle.** A structure belongs to one [`Scene`](crate::Scene): it is created for it (its
/// constructor, or [`AccelKind::visit`] with the scene), then [`Accel::update`] is called with a
/// [`Frame`] of that scene, once per frame and before any trace of it. Trace only the frame of
/// the last successful update: the structure reads that frame's vertices at trace time. Per-frame
/// structures rebuild or refit from whatever frame they are given; the structures built from
/// the whole animation ([`SpaceTimeKd`], [`TwoLevel`]) accept any time of their scene and
/// refuse, with an error, a frame whose triangle count differs from it.
///
/// **Input.** A [`Frame`] is valid by construction ([`Frame::new`] checks every index and mesh
/// range), so no structure checks indices again; vertices that are not finite make their
/// triangles never hit. Tracing a frame other than the last updated one breaks the rule above:
/// its hits are unspecified (debug builds assert the triangle count).
pub trait Accel: Send + Sync {
    /// Per-thread state: mailboxes, stacks, counters.
    type Scratch: Scratch;

    /// The structure's one name: on the command line ([`AccelKind::name`]) and in every report
    /// (`grid-cgt`, `kdtree-frustum`, `reference`, ...).
    fn name(&self) -> String;

    /// What a structure that chooses per scene picked, for reports (`auto` over one flat
    /// structure: `bvh`; `None` for the others and for a split into parts).
    fn picked(&self) -> Option<String> {
        None
    }

    /// Brings the structure up to date with `frame`, reusing its buffers between frames.
    fn update(&mut self, frame: &Frame) -> Result<UpdateStats>;

    /// The last update's time split by level, for structures with levels ([`TwoLevel`]).
    fn update_split(&self) -> Option<UpdateSplit> {
        None
    }

    /// The closest hit of `ray` in `frame`.
    fn intersect(&self, frame: &Frame, ray: &Ray, s: &mut Self::Scratch) -> Option<Hit>;

    /// True when anything lies on `ray` within its range.
    fn occluded(&self, frame: &Frame, ray: &Ray, s: &mut Self::Scratch) -> bool {
        self.intersect(frame, ray, s).is_some()
    }

    /// Closest hits of four rays (inactive lanes give `None`).
    fn intersect4(&self, frame: &Frame, rays: &Ray4, s: &mut Self::Scratch) -> Hit4 {
        std::array::from_fn(|i| {
            if rays.is_active(i) {
                self.intersect(frame, &rays.lane(i), s)
            } else {
                None
            }
        })
    }

    /// Closest hits of a tile of rays with a common origin; `out.len() == tile.dirs.len()`.
    fn trace_tile(
        &self,
        frame: &Frame,
        tile: &TileRays,
        out: &mut [Option<Hit>],
        s: &mut Self::Scratch,
    ) {
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.intersect(frame, &tile.ray(i), s);
        }
    }

    /// True when the full shading mode should decide shadows by [`Accel::occluded_tile`] (any
    /// hit short of the point, over `t ∈ [0, 1 − SHADOW_SLACK]`, [`crate::SHADOW_SLACK`]) instead of by closest hits and
    /// the exact rule of the renderer's shadow rays: the baselines whose own occlusion query is
    /// what a user of them would call (Embree's `rtcOccluded16`). False for every exact
    /// structure, whose shadows then agree with the reference's ray by ray.
    fn occlusion_shadows(&self) -> bool {
        false
    }

    /// For each ray of a tile with a common origin, whether anything lies on it within
    /// `[0, tile.t_max]`; `out.len() == tile.dirs.len()`.
    fn occluded_tile(
        &self,
        frame: &Frame,
        tile: &TileRays,
        out: &mut [bool],
        s: &mut Self::Scratch,
    ) {
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.occluded(frame, &tile.ray(i), s);
        }
    }
}
