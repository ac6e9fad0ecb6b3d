//! Bottom-level structures of a two-level scene behind one small enum, so another structure
//! (a refitted BVH) plugs in as one more variant: a match arm in each method below and a
//! [`BottomKind`] for the plan.

use super::TwoLevelScratch;
use crate::accel::kdtree::{KdMode, KdParams, KdTreeAccel};
use crate::accel::{Accel, BvhAccel, BvhMode, Grid, TileRays, UpdateStats};
use crate::error::Result;
use crate::math::{Hit, Ray};
use crate::scene::Frame;

/// Which bottom level a part gets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum BottomKind {
    /// SAH kd-tree at full quality (Wald–Havran constants, perfect splits), built once; tiles by
    /// frustum traversal.
    KdFull,
    /// Uniform grid with 16×16 coherent grid traversal, rebuilt every frame.
    GridCgt,
    /// The 4-wide BVH (`bvh`): built once for a static part; refitted per frame (rebuilt when
    /// its SAH cost has grown 1.5×) for a moving one; tiles as 8×8-ray frustum packets.
    Bvh,
    /// Rigid instances: one `bvh` per shape built once in object space, shared by the
    /// instances drawing it, placed per frame by each instance's transform (rays transformed
    /// for culling, triangles tested in world space). As a part's bottom level (never chosen
    /// so by a plan) it is the world-space `Bvh`.
    ObjectBvh,
}

impl BottomKind {
    /// The name the plan prints.
    pub fn name(self) -> &'static str {
        match self {
            BottomKind::KdFull => "kdtree-frustum (SAH, full quality, built once)",
            BottomKind::GridCgt => "grid-cgt (rebuilt per frame)",
            BottomKind::Bvh => "bvh (built once, refitted per frame when moving)",
            BottomKind::ObjectBvh => {
                "bvh per shape in object space (built once, placed per frame by transform)"
            }
        }
    }
}

/// A bottom-level structure.
pub(crate) enum Bottom {
    Kd(Box<KdTreeAccel>),
    Grid(Box<Grid>),
    Bvh(Box<BvhAccel>),
}

impl Bottom {
    /// An empty structure of `kind` (call [`Bottom::update`]).
    pub(crate) fn new(kind: BottomKind) -> Bottom {
        match kind {
            BottomKind::KdFull => Bottom::Kd(Box::new(KdTreeAccel {
                params: KdParams::wald_havran(),
                ..KdTreeAccel::new(KdMode::Frustum)
            })),
            BottomKind::GridCgt => Bottom::Grid(Box::new(Grid::cgt(16).unwrap_or_default())),
            BottomKind::Bvh | BottomKind::ObjectBvh => {
                Bottom::Bvh(Box::new(BvhAccel::new(BvhMode::Refit)))
            }
        }
    }

    pub(crate) fn update(&mut self, frame: &Frame) -> Result<UpdateStats> {
        match self {
            Bottom::Kd(k) => k.update(frame),
            Bottom::Grid(g) => g.update(frame),
            Bottom::Bvh(b) => b.update(frame),
        }
    }

    #[inline]
    pub(crate) fn intersect(
        &self,
        frame: &Frame,
        ray: &Ray,
        s: &mut TwoLevelScratch,
    ) -> Option<Hit> {
        match self {
            Bottom::Kd(k) => k.intersect(frame, ray, &mut s.kd),
            Bottom::Grid(g) => g.intersect(frame, ray, &mut s.grid),
            Bottom::Bvh(b) => b.intersect(frame, ray, &mut s.kd),
        }
    }

    pub(crate) fn trace_tile(
        &self,
        frame: &Frame,
        tile: &TileRays,
        out: &mut [Option<Hit>],
        s: &mut TwoLevelScratch,
    ) {
        match self {
            Bottom::Kd(k) => k.trace_tile(frame, tile, out, &mut s.kd),
            Bottom::Grid(g) => g.trace_tile(frame, tile, out, &mut s.grid),
            Bottom::Bvh(b) => b.trace_tile(frame, tile, out, &mut s.kd),
        }
    }
}
