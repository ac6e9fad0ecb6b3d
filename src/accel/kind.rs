//! Choosing a structure at run time. [`Accel`] has an associated scratch type, so it is not
//! object safe; the edge of the program names a structure with [`AccelKind`] and hands the
//! concrete value to an [`AccelVisitor`], which is generic over it.

use super::kdtree::{KdMode, KdTreeAccel};
use super::lerp::{KeyLerp, LERP_KEY_STEP};
use super::GridKernel;
use super::{
    Accel, BruteF32, BvhAccel, BvhMode, Grid, Kernel, Plan, Reference, SpaceTimeKd,
    SpaceTimeParams, TwoLevel,
};
#[cfg(feature = "embree")]
use super::{EmbreeAccel, EmbreeBuild, EmbreeInstanced, EmbreePacket};
use super::{Hit4, TileRays, UpdateSplit, UpdateStats};
#[cfg(feature = "obvhs")]
use super::{ObvhsBvh, ObvhsMode};
use crate::error::{Error, Result};
use crate::geom::kernel::{MollerTrumbore, WatertightNoFallback};
use crate::math::{Hit, Ray};
use crate::scene::{Frame, Scene};
use crate::simd::Ray4;

/// The structures the CLI and the report can run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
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
    #[cfg(feature = "obvhs")]
    ObvhsRebuild,
    /// obvhs Bvh2 refitted every frame (topology of the first frame).
    #[cfg(feature = "obvhs")]
    ObvhsRefit,
    /// obvhs CWBVH rebuilt every frame.
    #[cfg(feature = "obvhs")]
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
    /// Embree 3's two-level instancing for `auto`'s partition: static and rigid meshes in child
    /// scenes committed once (rigid ones instanced by transform), deforming ones refitted per
    /// frame, `rtcIntersect16`. Needs [`AccelKind::visit`].
    #[cfg(feature = "embree")]
    EmbreeInst16,
    /// Our 4-wide BVH: refitted per frame, rebuilt when its SAH cost has grown past the
    /// threshold; tiles as large frustum-culled packets.
    Bvh,
    /// Our 4-wide BVH rebuilt every frame.
    BvhRebuild,
    /// Space-time kd-tree by motion decomposition: built once from the whole scene, so it needs
    /// [`AccelKind::visit`].
    SpaceTime,
    /// Chosen by motion class and size ([`Plan`]): the two-level split (static meshes in a
    /// `bvh` built once, rigid ones as placed instances, deforming clusters refitted) when at
    /// least 16384 triangles and 25 % of the scene are static or rigid and something moves
    /// (flat from the second frame when a frame traces more rays than those triangles), else
    /// the flat `bvh` refitted per frame. Needs [`AccelKind::visit`].
    Auto,
    /// The two-level scene whatever the sizes ([`Plan::split`]): static meshes in a `bvh`
    /// built once, rigid ones as instances of object-space trees, deforming ones in per-frame
    /// parts. Needs [`AccelKind::visit`].
    TwoLevel,
    /// Inexact knob: the per-frame grid traced per ray with Möller–Trumbore.
    GridMt,
    /// Inexact knob: the per-frame grid traced per ray with the f32 watertight test without its
    /// f64 fallback.
    GridNoFallback,
    /// Inexact knob: obvhs Bvh2 rebuilt every frame, Möller–Trumbore.
    #[cfg(feature = "obvhs")]
    ObvhsMt,
    /// Inexact knob: the space-time kd-tree with its bounds sampled at
    /// [`SPACETIME_COARSE_SAMPLES`] times only, more coarsely than the animation's keys (the
    /// error of the motion model itself).
    SpaceTimeCoarse,
    /// Inexact knob: the kd-tree's frustum traversal with each block's frustum bounded by its
    /// corner rays only; measured on shadow-ray tiles, where directions are scattered (camera
    /// tiles are regular grids, on which corner rays bound every ray).
    KdTreeFrustumCorners,
    /// Inexact knob: our BVH over vertex positions interpolated linearly between keys sampled
    /// every [`LERP_KEY_STEP`] frames instead of the evaluated animation (needs
    /// [`AccelKind::visit`]).
    BvhLerpKeys,
    /// Inexact knob: shadow rays by an ε offset (from the point towards the light, from
    /// `t = SHADOW_EPS`, any hit shadows) instead of the exact rule, traced by our BVH;
    /// measured on shadow rays against the exact rule's visibility.
    BvhShadowEps,
    /// Embree 3 with `RTC_SCENE_FLAG_ROBUST`, rebuilt per frame, `rtcIntersect1`.
    #[cfg(feature = "embree")]
    EmbreeRobustLow1,
    /// Embree 3 with `RTC_SCENE_FLAG_ROBUST`, rebuilt per frame, `rtcIntersect16`.
    #[cfg(feature = "embree")]
    EmbreeRobustLow16,
    /// Embree 3 with `RTC_SCENE_FLAG_ROBUST`, refitted per frame, `rtcIntersect1`.
    #[cfg(feature = "embree")]
    EmbreeRobustRefit1,
    /// Embree 3 with `RTC_SCENE_FLAG_ROBUST`, refitted per frame, `rtcIntersect16`.
    #[cfg(feature = "embree")]
    EmbreeRobustRefit16,
}

/// Samples of the animation the `spacetime-coarse` row bounds its motion with.
pub const SPACETIME_COARSE_SAMPLES: usize = 4;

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
        #[cfg(feature = "obvhs")]
        AccelKind::ObvhsRebuild,
        #[cfg(feature = "obvhs")]
        AccelKind::ObvhsRefit,
        #[cfg(feature = "obvhs")]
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
        #[cfg(feature = "embree")]
        AccelKind::EmbreeInst16,
        AccelKind::SpaceTime,
        AccelKind::Auto,
        AccelKind::TwoLevel,
        AccelKind::GridMt,
        AccelKind::GridNoFallback,
        #[cfg(feature = "obvhs")]
        AccelKind::ObvhsMt,
        AccelKind::SpaceTimeCoarse,
        AccelKind::KdTreeFrustumCorners,
        AccelKind::BvhLerpKeys,
        AccelKind::BvhShadowEps,
        #[cfg(feature = "embree")]
        AccelKind::EmbreeRobustLow1,
        #[cfg(feature = "embree")]
        AccelKind::EmbreeRobustLow16,
        #[cfg(feature = "embree")]
        AccelKind::EmbreeRobustRefit1,
        #[cfg(feature = "embree")]
        AccelKind::EmbreeRobustRefit16,
    ];

    /// True for the structures that must agree with the reference on every ray (the watertight
    /// kernel with its fallback and a conservative structure); false for the inexact knobs and
    /// the baselines with their own kernels (Möller–Trumbore, Embree).
    pub fn is_exact(self) -> bool {
        match self {
            AccelKind::BruteMt
            | AccelKind::GridMt
            | AccelKind::GridNoFallback
            | AccelKind::SpaceTimeCoarse
            | AccelKind::KdTreeFrustumCorners
            | AccelKind::BvhLerpKeys
            | AccelKind::BvhShadowEps => false,
            #[cfg(feature = "obvhs")]
            AccelKind::ObvhsMt => false,
            #[cfg(feature = "embree")]
            AccelKind::EmbreeLow1
            | AccelKind::EmbreeLow16
            | AccelKind::EmbreeRefit1
            | AccelKind::EmbreeRefit16
            | AccelKind::EmbreeInst16
            | AccelKind::EmbreeRobustLow1
            | AccelKind::EmbreeRobustLow16
            | AccelKind::EmbreeRobustRefit1
            | AccelKind::EmbreeRobustRefit16 => false,
            _ => true,
        }
    }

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
            #[cfg(feature = "obvhs")]
            AccelKind::ObvhsRebuild => "obvhs-rebuild",
            #[cfg(feature = "obvhs")]
            AccelKind::ObvhsRefit => "obvhs-refit",
            #[cfg(feature = "obvhs")]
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
            #[cfg(feature = "embree")]
            AccelKind::EmbreeInst16 => "embree-inst-16",
            AccelKind::SpaceTime => "spacetime",
            AccelKind::Auto => "auto",
            AccelKind::TwoLevel => "two-level",
            AccelKind::GridMt => "grid-mt",
            AccelKind::GridNoFallback => "grid-nofallback",
            #[cfg(feature = "obvhs")]
            AccelKind::ObvhsMt => "obvhs-mt",
            AccelKind::SpaceTimeCoarse => "spacetime-coarse",
            AccelKind::KdTreeFrustumCorners => "kdtree-frustum-corners",
            AccelKind::BvhLerpKeys => "bvh-lerp4",
            AccelKind::BvhShadowEps => "bvh-shadow-eps",
            #[cfg(feature = "embree")]
            AccelKind::EmbreeRobustLow1 => "embree-robust-low-1",
            #[cfg(feature = "embree")]
            AccelKind::EmbreeRobustLow16 => "embree-robust-low-16",
            #[cfg(feature = "embree")]
            AccelKind::EmbreeRobustRefit1 => "embree-robust-refit-1",
            #[cfg(feature = "embree")]
            AccelKind::EmbreeRobustRefit16 => "embree-robust-refit-16",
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

    /// The structures that need no scene: built empty, hands them to `v`. Errors for
    /// [`AccelKind::preprocesses`] kinds and for a packet size [`Grid::cgt`] refuses.
    fn visit_empty<V: AccelVisitor>(self, v: V) -> Result<V::Output> {
        Ok(match self {
            AccelKind::Reference => v.visit(Reference),
            AccelKind::Brute => v.visit(BruteF32::default()),
            AccelKind::BruteMt => v.visit(BruteF32 {
                kernel: Kernel::MollerTrumbore,
            }),
            AccelKind::Grid => v.visit(Grid::dda()),
            AccelKind::GridCgt(n) => v.visit(Grid::cgt(n)?),
            AccelKind::KdTree => v.visit(KdTreeAccel::new(KdMode::Single)),
            AccelKind::KdTreePacket => v.visit(KdTreeAccel::new(KdMode::Packet)),
            AccelKind::KdTreeFrustum => v.visit(KdTreeAccel::new(KdMode::Frustum)),
            #[cfg(feature = "obvhs")]
            AccelKind::ObvhsRebuild => v.visit(ObvhsBvh::new(ObvhsMode::Rebuild)),
            #[cfg(feature = "obvhs")]
            AccelKind::ObvhsRefit => v.visit(ObvhsBvh::new(ObvhsMode::Refit)),
            #[cfg(feature = "obvhs")]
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
            AccelKind::GridMt => v.visit(GridKernel::<MollerTrumbore>::default()),
            AccelKind::GridNoFallback => v.visit(GridKernel::<WatertightNoFallback>::default()),
            #[cfg(feature = "obvhs")]
            AccelKind::ObvhsMt => {
                v.visit(ObvhsBvh::<MollerTrumbore>::with_kernel(ObvhsMode::Rebuild))
            }
            AccelKind::KdTreeFrustumCorners => v.visit(KdTreeAccel::new(KdMode::FrustumCorners)),
            AccelKind::BvhShadowEps => v.visit(Named::new(self, BvhAccel::new(BvhMode::Refit))),
            #[cfg(feature = "embree")]
            AccelKind::EmbreeRobustLow1 => {
                v.visit(EmbreeAccel::new(EmbreeBuild::Low, EmbreePacket::Single).robust(true))
            }
            #[cfg(feature = "embree")]
            AccelKind::EmbreeRobustLow16 => {
                v.visit(EmbreeAccel::new(EmbreeBuild::Low, EmbreePacket::Packet16).robust(true))
            }
            #[cfg(feature = "embree")]
            AccelKind::EmbreeRobustRefit1 => {
                v.visit(EmbreeAccel::new(EmbreeBuild::Refit, EmbreePacket::Single).robust(true))
            }
            #[cfg(feature = "embree")]
            AccelKind::EmbreeRobustRefit16 => {
                v.visit(EmbreeAccel::new(EmbreeBuild::Refit, EmbreePacket::Packet16).robust(true))
            }
            #[cfg(feature = "embree")]
            AccelKind::EmbreeInst16 => {
                return Err(Error::arg(
                    "accel",
                    format!("`{}` is built from the whole scene", self.name()),
                ))
            }
            AccelKind::SpaceTime
            | AccelKind::SpaceTimeCoarse
            | AccelKind::Auto
            | AccelKind::TwoLevel
            | AccelKind::BvhLerpKeys => {
                return Err(Error::arg(
                    "accel",
                    format!("`{}` is built from the whole scene", self.name()),
                ))
            }
        })
    }

    /// True for the structures built once from the whole animation ([`AccelKind::visit`]
    /// preprocesses them).
    pub fn preprocesses(self) -> bool {
        #[cfg(feature = "embree")]
        if self == AccelKind::EmbreeInst16 {
            return true;
        }
        matches!(
            self,
            AccelKind::SpaceTime
                | AccelKind::SpaceTimeCoarse
                | AccelKind::Auto
                | AccelKind::TwoLevel
                | AccelKind::BvhLerpKeys
        )
    }

    /// Prepares the structure for `scene` and hands it to `v`: the one entry point for every
    /// kind. Structures that preprocess the whole animation (the space-time kd-tree, `auto`)
    /// are built from `scene` here; the others start empty. Either way the rule of [`Accel`]
    /// holds: call [`Accel::update`] with a frame of `scene` before tracing it. An invalid
    /// packet size (`GridCgt(3)`) is an error.
    pub fn visit<V: AccelVisitor>(self, scene: &Scene, v: V) -> Result<V::Output> {
        match self {
            AccelKind::SpaceTime => {
                Ok(v.visit(SpaceTimeKd::build(scene, SpaceTimeParams::default())?))
            }
            AccelKind::Auto => {
                let auto = TwoLevel::build(scene, &Plan::for_scene(scene))?;
                Ok(v.visit(Named {
                    pick: true,
                    ..Named::new(self, auto)
                }))
            }
            AccelKind::TwoLevel => Ok(v.visit(TwoLevel::build(scene, &Plan::split(scene))?)),
            #[cfg(feature = "embree")]
            AccelKind::EmbreeInst16 => Ok(v.visit(EmbreeInstanced::build(scene)?)),
            AccelKind::SpaceTimeCoarse => {
                let params = SpaceTimeParams {
                    sampled_frames: SPACETIME_COARSE_SAMPLES,
                    ..SpaceTimeParams::default()
                };
                Ok(v.visit(Named::new(self, SpaceTimeKd::build(scene, params)?)))
            }
            AccelKind::BvhLerpKeys => Ok(v.visit(KeyLerp::build(
                scene,
                BvhAccel::new(BvhMode::Refit),
                LERP_KEY_STEP,
            )?)),
            k => k.visit_empty(v),
        }
    }
}

/// Code that runs with a concrete structure chosen at run time.
pub trait AccelVisitor {
    /// What [`AccelVisitor::visit`] returns.
    type Output;
    /// Runs with the concrete structure.
    fn visit<A: Accel + 'static>(self, accel: A) -> Self::Output;
}

/// A structure under the name of the kind that chose it, for the kinds that share a type with
/// another kind (`auto` and `two-level`, `spacetime-coarse`, `bvh-shadow-eps`); with `pick`, it
/// reports what the inner structure picked (the split into parts when it names nothing).
struct Named<A> {
    name: &'static str,
    pick: bool,
    inner: A,
}

impl<A: Accel> Named<A> {
    fn new(kind: AccelKind, inner: A) -> Self {
        Named {
            name: kind.name(),
            pick: false,
            inner,
        }
    }
}

impl<A: Accel> Accel for Named<A> {
    type Scratch = A::Scratch;

    fn name(&self) -> String {
        self.name.into()
    }
    fn picked(&self) -> Option<String> {
        let p = self.inner.picked();
        if self.pick {
            p.or_else(|| Some(self.inner.name()))
        } else {
            p
        }
    }
    fn update(&mut self, frame: &Frame) -> Result<UpdateStats> {
        self.inner.update(frame)
    }
    fn update_split(&self) -> Option<UpdateSplit> {
        self.inner.update_split()
    }
    #[inline]
    fn intersect(&self, frame: &Frame, ray: &Ray, s: &mut A::Scratch) -> Option<Hit> {
        self.inner.intersect(frame, ray, s)
    }
    #[inline]
    fn occluded(&self, frame: &Frame, ray: &Ray, s: &mut A::Scratch) -> bool {
        self.inner.occluded(frame, ray, s)
    }
    #[inline]
    fn intersect4(&self, frame: &Frame, rays: &Ray4, s: &mut A::Scratch) -> Hit4 {
        self.inner.intersect4(frame, rays, s)
    }
    #[inline]
    fn trace_tile(
        &self,
        frame: &Frame,
        tile: &TileRays,
        out: &mut [Option<Hit>],
        s: &mut A::Scratch,
    ) {
        self.inner.trace_tile(frame, tile, out, s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Name;
    impl AccelVisitor for Name {
        type Output = String;
        fn visit<A: Accel + 'static>(self, accel: A) -> String {
            accel.name()
        }
    }

    /// One entry point for every kind: each builds for a scene, and a packet size the grid does
    /// not support is an error rather than a silent 16×16.
    #[test]
    fn visit_builds_every_kind_and_refuses_bad_packets() {
        let scene = crate::scene::procedural::Procedural::Wave
            .build(500, 2)
            .expect("scene");
        for &k in AccelKind::ALL {
            let name = k
                .visit(&scene, Name)
                .unwrap_or_else(|e| panic!("{}: {e}", k.name()));
            assert_eq!(name, k.name(), "one name per structure");
        }
        for n in [0, 3, 5, 32] {
            assert!(AccelKind::GridCgt(n).visit(&scene, Name).is_err(), "{n}");
        }
    }
}
