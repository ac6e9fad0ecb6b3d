//! Choosing a structure at run time. [`Accel`] has an associated scratch type, so it is not
//! object safe; the edge of the program names a structure with [`AccelKind`] and hands the
//! concrete value to an [`AccelVisitor`], which is generic over it.

use super::kdtree::{KdMode, KdTreeAccel};
use super::{
    Accel, BruteF32, BvhAccel, BvhMode, Grid, Kernel, ObvhsBvh, ObvhsMode, Reference, SpaceTimeKd,
    SpaceTimeParams,
};
#[cfg(feature = "embree")]
use super::{EmbreeAccel, EmbreeBuild, EmbreePacket};
use crate::error::{Error, Result};
use crate::scene::Scene;

/// The structures the CLI and the report can run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum AccelKind {
    /// f64 brute force: the truth.
    Reference,
    /// f32 watertight brute force.
    Brute,
    /// f32 Möller–Trumbore brute force (not watertight).
    BruteMt,
    /// Per-frame uniform grid, 3D-DDA per ray.
    Grid,
    /// Per-frame uniform grid, coherent grid traversal of `n × n` packets (2, 4, 8, 16; the
    /// name `grid-cgt` is 16, the default).
    GridCgt(u32),
    /// SAH kd-tree rebuilt per frame, single rays.
    KdTree,
    /// SAH kd-tree, 4-ray packets.
    KdTreePacket,
    /// SAH kd-tree, frustum traversal of tiles (MLRTA-style entry points).
    KdTreeFrustum,
    /// obvhs Bvh2 rebuilt every frame (fastest preset).
    ObvhsRebuild,
    /// obvhs Bvh2 refitted every frame (topology of the first frame).
    ObvhsRefit,
    /// obvhs CWBVH rebuilt every frame.
    ObvhsCwbvh,
    /// Embree 3, rebuilt per frame (`RTC_BUILD_QUALITY_LOW`), `rtcIntersect1`.
    #[cfg(feature = "embree")]
    EmbreeLow1,
    /// Embree 3, rebuilt per frame, coherent `rtcIntersect16` packets.
    #[cfg(feature = "embree")]
    EmbreeLow16,
    /// Embree 3, refitted per frame (`RTC_BUILD_QUALITY_REFIT`), `rtcIntersect1`.
    #[cfg(feature = "embree")]
    EmbreeRefit1,
    /// Embree 3, refitted per frame, coherent `rtcIntersect16` packets.
    #[cfg(feature = "embree")]
    EmbreeRefit16,
    /// Our 4-wide BVH: refitted per frame, rebuilt when its SAH cost has grown past the
    /// threshold; tiles as large frustum-culled packets.
    Bvh,
    /// Our 4-wide BVH rebuilt every frame.
    BvhRebuild,
    /// Space-time kd-tree by motion decomposition: built once from the whole scene, so it needs
    /// [`AccelKind::visit_scene`].
    SpaceTime,
}

impl AccelKind {
    /// Every kind, in report order.
    pub const ALL: &'static [AccelKind] = &[
        AccelKind::Reference,
        AccelKind::Brute,
        AccelKind::BruteMt,
        AccelKind::Grid,
        AccelKind::GridCgt(16),
        AccelKind::GridCgt(2),
        AccelKind::GridCgt(4),
        AccelKind::GridCgt(8),
        AccelKind::KdTree,
        AccelKind::KdTreePacket,
        AccelKind::KdTreeFrustum,
        AccelKind::ObvhsRebuild,
        AccelKind::ObvhsRefit,
        AccelKind::ObvhsCwbvh,
        AccelKind::Bvh,
        AccelKind::BvhRebuild,
        #[cfg(feature = "embree")]
        AccelKind::EmbreeLow1,
        #[cfg(feature = "embree")]
        AccelKind::EmbreeLow16,
        #[cfg(feature = "embree")]
        AccelKind::EmbreeRefit1,
        #[cfg(feature = "embree")]
        AccelKind::EmbreeRefit16,
        AccelKind::SpaceTime,
    ];

    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            AccelKind::Reference => "reference",
            AccelKind::Brute => "brute",
            AccelKind::BruteMt => "brute-mt",
            AccelKind::Grid => "grid",
            AccelKind::GridCgt(2) => "grid-cgt2",
            AccelKind::GridCgt(4) => "grid-cgt4",
            AccelKind::GridCgt(8) => "grid-cgt8",
            AccelKind::GridCgt(_) => "grid-cgt",
            AccelKind::KdTree => "kdtree",
            AccelKind::KdTreePacket => "kdtree-packet",
            AccelKind::KdTreeFrustum => "kdtree-frustum",
            AccelKind::ObvhsRebuild => "obvhs-rebuild",
            AccelKind::ObvhsRefit => "obvhs-refit",
            AccelKind::ObvhsCwbvh => "obvhs-cwbvh",
            AccelKind::Bvh => "bvh",
            AccelKind::BvhRebuild => "bvh-rebuild",
            #[cfg(feature = "embree")]
            AccelKind::EmbreeLow1 => "embree-low-1",
            #[cfg(feature = "embree")]
            AccelKind::EmbreeLow16 => "embree-low-16",
            #[cfg(feature = "embree")]
            AccelKind::EmbreeRefit1 => "embree-refit-1",
            #[cfg(feature = "embree")]
            AccelKind::EmbreeRefit16 => "embree-refit-16",
            AccelKind::SpaceTime => "spacetime",
        }
    }

    /// Parses a name from [`AccelKind::ALL`].
    pub fn parse(s: &str) -> Result<Self> {
        Self::ALL
            .iter()
            .copied()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                let names: Vec<_> = Self::ALL.iter().map(|k| k.name()).collect();
                Error::arg(
                    "accel",
                    format!(
                        "unknown structure `{s}` (expected one of {})",
                        names.join(", ")
                    ),
                )
            })
    }

    /// Builds the structure (empty; call [`Accel::update`]) and hands it to `v`.
    pub fn visit<V: AccelVisitor>(self, v: V) -> V::Output {
        match self {
            AccelKind::Reference => v.visit(Reference),
            AccelKind::Brute => v.visit(BruteF32::default()),
            AccelKind::BruteMt => v.visit(BruteF32 {
                kernel: Kernel::MollerTrumbore,
            }),
            AccelKind::Grid => v.visit(Grid::dda()),
            AccelKind::GridCgt(n) => v.visit(Grid::cgt(n).unwrap_or_default()),
            AccelKind::KdTree => v.visit(KdTreeAccel::new(KdMode::Single)),
            AccelKind::KdTreePacket => v.visit(KdTreeAccel::new(KdMode::Packet)),
            AccelKind::KdTreeFrustum => v.visit(KdTreeAccel::new(KdMode::Frustum)),
            AccelKind::ObvhsRebuild => v.visit(ObvhsBvh::new(ObvhsMode::Rebuild)),
            AccelKind::ObvhsRefit => v.visit(ObvhsBvh::new(ObvhsMode::Refit)),
            AccelKind::ObvhsCwbvh => v.visit(ObvhsBvh::new(ObvhsMode::Cwbvh)),
            AccelKind::Bvh => v.visit(BvhAccel::new(BvhMode::Refit)),
            AccelKind::BvhRebuild => v.visit(BvhAccel::new(BvhMode::Rebuild)),
            #[cfg(feature = "embree")]
            AccelKind::EmbreeLow1 => {
                v.visit(EmbreeAccel::new(EmbreeBuild::Low, EmbreePacket::Single))
            }
            #[cfg(feature = "embree")]
            AccelKind::EmbreeLow16 => {
                v.visit(EmbreeAccel::new(EmbreeBuild::Low, EmbreePacket::Packet16))
            }
            #[cfg(feature = "embree")]
            AccelKind::EmbreeRefit1 => {
                v.visit(EmbreeAccel::new(EmbreeBuild::Refit, EmbreePacket::Single))
            }
            #[cfg(feature = "embree")]
            AccelKind::EmbreeRefit16 => {
                v.visit(EmbreeAccel::new(EmbreeBuild::Refit, EmbreePacket::Packet16))
            }
            // Not preprocessed: its `update` reports that it needs the scene.
            AccelKind::SpaceTime => v.visit(SpaceTimeKd::default()),
        }
    }

    /// True for the structures built once from the whole animation ([`AccelKind::visit_scene`]
    /// preprocesses them).
    pub fn preprocesses(self) -> bool {
        matches!(self, AccelKind::SpaceTime)
    }

    /// Like [`AccelKind::visit`], but structures that preprocess the whole animation (the
    /// space-time kd-tree) are built from `scene` first.
    pub fn visit_scene<V: AccelVisitor>(self, scene: &Scene, v: V) -> Result<V::Output> {
        match self {
            AccelKind::SpaceTime => {
                Ok(v.visit(SpaceTimeKd::build(scene, SpaceTimeParams::default())?))
            }
            k => Ok(k.visit(v)),
        }
    }
}

/// Code that runs with a concrete structure chosen at run time.
pub trait AccelVisitor {
    type Output;
    fn visit<A: Accel + 'static>(self, accel: A) -> Self::Output;
}
