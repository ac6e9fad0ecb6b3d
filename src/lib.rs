#![warn(missing_docs, unreachable_pub)]
//! # dynray
//!
//! Exact, fast CPU ray casting of **animated** triangle scenes.
//!
//! A [`Scene`] holds meshes with constant connectivity and an [`Animation`] that
//! evaluates every vertex at a time `t` into a reused [`Frame`]. An acceleration
//! structure implementing [`Accel`] is updated per frame and traced with single rays,
//! 4-ray packets or whole tiles of coherent rays; [`Renderer`] cuts the image into `k·n`
//! tiles on rayon's work-stealing pool. Every structure is checked ray by ray against the f64
//! watertight [`Reference`] ([`verify`]).
//!
//! ```
//! use dynray::procedural::Procedural;
//! use dynray::{render_frame, Aovs, BruteF32, RenderSettings};
//!
//! let scene = Procedural::Wave.build(2_000, 7)?;
//! let settings = RenderSettings { width: 32, height: 32, tiles_per_thread: 4, aovs: Aovs::default() };
//! let film = render_frame(&mut BruteF32::default(), &scene, 0.5, &settings)?;
//! let hits = film.depth.as_ref().unwrap().iter().filter(|z| z.is_finite()).count();
//! assert!(hits > 0);
//! # Ok::<(), dynray::Error>(())
//! ```
//!
//! ## The public surface
//! Everything a library user needs is re-exported flat at the crate root (`dynray::Scene`,
//! `dynray::Grid`, `dynray::Renderer`, ...); the modules that implement it are private. A few
//! namespaces stay public where the name alone would be vague or the items belong together:
//! - [`procedural`]: the built-in animated test scenes and their random generator;
//! - [`io`]: loaders (glTF, OBJ files and sequences) and writers (EXR, PNG), with atomic writes;
//! - [`verify`]: ray-by-ray verdicts against the f64 reference and the f32 error bound;
//! - [`kernels`]: the ray/triangle kernels and the SIMD lane types the structures are built
//!   from, for writing or checking a structure of your own;
//! - [`budget`]: the process-wide memory budget every structure checks before it allocates;
//! - `report` (feature `report`): the speed-against-error benchmark report.
//!
//! Public enums and error types are `#[non_exhaustive]`: new structures, knobs and error cases
//! may be added in minor versions.
//!
//! ## Features
//! | feature | default | what |
//! |---|---|---|
//! | `cli` | yes | the `dynray` binary (clap, anyhow, indicatif) |
//! | `gltf` | yes | glTF 2.0 / GLB loader |
//! | `obj` | yes | OBJ loader (files and numbered sequences) |
//! | `textures` | with `gltf` | PNG/JPEG texture decoding (the `image` crate) |
//! | `exr` | yes | OpenEXR writer and PNG previews |
//! | `parallel` | yes | parallel per-frame builds |
//! | `report` | with `cli` | the speed-against-error report (plotters, serde_json) |
//! | `obvhs` | with `cli` | the obvhs BVH baseline |
//! | `embree` | no | the Embree 3 baseline (links the system's libembree3) |
//! | `stats` | no | traversal counters |
//! | `force-scalar` | no | scalar lanes everywhere (same images) |

mod accel;
pub mod budget;
mod error;
mod geom;
pub mod io;
mod math;
mod render;
#[cfg(feature = "report")]
pub mod report;
mod scene;
mod simd;
pub mod verify;

pub use accel::{
    Accel, AccelKind, AccelVisitor, BottomKind, BoxPrims, BruteF32, Bvh, BvhAccel, BvhMode,
    ClusterParams, Counters, Grid, GridConfig, GridKernel, GridScratch, Hit4, KdBuildScratch,
    KdBuildStats, KdMode, KdParams, KdPrimitives, KdTree, KdTreeAccel, Kernel, KeyLerp,
    PerFrameBoxKd, Plan, RefHit, Reference, Scratch, SpaceTimeKd, SpaceTimeParams, TileRays,
    Traversal, TriangleBoxPrims, TrianglePrims, TwoLevel, UpdateSplit, UpdateStats, LERP_KEY_STEP,
    SPACETIME_COARSE_SAMPLES,
};
#[cfg(feature = "embree")]
pub use accel::{EmbreeAccel, EmbreeBuild, EmbreeInstanced, EmbreePacket};
#[cfg(feature = "obvhs")]
pub use accel::{ObvhsBvh, ObvhsMode};
pub use error::{Error, Result};
pub use math::{Aabb, Hit, Ray};
pub use render::{
    render_frame, Aovs, Film, Light, RenderSettings, Renderer, ShadeMode, Shading,
    DEFAULT_TILES_PER_THREAD, SHADOW_SLACK,
};
pub use scene::procedural;
pub use scene::{
    fit_camera, Animation, Camera, CameraBasis, CameraTrack, Fit, Frame, Keyframes, Mesh,
    MeshMotion, MeshRange, MotionKind, Scene, StaticPositions, FIT_MARGIN,
};
pub use scene::{
    linear_to_srgb, srgb_to_linear, AlphaMode, Appearance, Filter, Image, Material, PunctualKind,
    PunctualLight, PunctualSource, Texture, TextureRef, Wrap,
};
pub use simd::Ray4;

pub use glam;

pub(crate) use accel::count;

/// Ray/triangle kernels and SIMD lane types: the building blocks of the structures, for writing
/// or checking a structure of your own.
///
/// * The watertight test (Woop, Benthin and Wald, JCGT 2013) in f32 with its f64 fallback
///   ([`intersect_f32`](kernels::intersect_f32)) and in f64
///   ([`intersect_f64`](kernels::intersect_f64)); Möller–Trumbore
///   ([`moller_trumbore`](kernels::moller_trumbore)) as a measured, inexact knob.
/// * Four-lane types ([`F32x4`](kernels::F32x4), [`M32x4`](kernels::M32x4)) on SSE2/NEON with
///   a scalar twin ([`kernels::scalar`]) that gives the same bits, 4-ray slab and triangle tests,
///   N-wide tests with run-time ISA dispatch ([`Isa`](kernels::Isa)), and the packet
///   [`Frustum`](kernels::Frustum).
pub mod kernels {
    pub use crate::geom::kernel::{MollerTrumbore, Watertight, WatertightNoFallback};
    pub use crate::geom::moller::intersect as moller_trumbore;
    pub use crate::geom::watertight::{intersect_f32, intersect_f64, RayPre, RayPre64, TriHit64};
    pub use crate::geom::{geometric_normal, is_degenerate, TriHit};
    pub use crate::simd::scalar;
    pub use crate::simd::{
        dirs_soa, intersect_tri4, intersect_tri4_permuted, intersect_tri4_shared, intersect_tri_n,
        intersect_tri_n_isa, slab4, slab4_signs, slab_n, slab_n_isa, F32x4, Frustum, Isa, M32x4,
        PacketSigns, PermutedTri, Ray16, Ray8, RayN, RayPre4, RayPreN, SharedTri, SlabN, TriN,
        BACKEND,
    };
}
