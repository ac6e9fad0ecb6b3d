//! # dynray
//!
//! Exact, fast CPU ray casting of **animated** triangle scenes.
//!
//! A [`scene::Scene`] holds meshes with constant connectivity and an [`scene::Animation`] that
//! evaluates every vertex at a time `t` into a reused [`scene::Frame`]. An acceleration
//! structure implementing [`accel::Accel`] is updated per frame and traced with single rays,
//! 4-ray packets or whole tiles of coherent rays; [`render::Renderer`] cuts the image into `k·n`
//! tiles on rayon's work-stealing pool. Every structure is checked ray by ray against the f64
//! watertight [`accel::Reference`] ([`verify`]).
//!
//! ```
//! use dynray::accel::BruteF32;
//! use dynray::render::{render_frame, Aovs, RenderSettings};
//! use dynray::scene::procedural::Procedural;
//!
//! let scene = Procedural::Wave.build(2_000, 7)?;
//! let settings = RenderSettings { width: 32, height: 32, tiles_per_thread: 4, aovs: Aovs::default() };
//! let film = render_frame(&mut BruteF32::default(), &scene, 0.5, &settings)?;
//! let hits = film.depth.as_ref().unwrap().iter().filter(|z| z.is_finite()).count();
//! assert!(hits > 0);
//! # Ok::<(), dynray::Error>(())
//! ```
//!
//! ## Features
//! | feature | default | what |
//! |---|---|---|
//! | `cli` | yes | the `dynray` binary (clap, anyhow, indicatif) |
//! | `gltf` | yes | glTF 2.0 / GLB loader |
//! | `obj` | yes | OBJ loader (files and numbered sequences) |
//! | `exr` | yes | OpenEXR writer and PNG previews |
//! | `parallel` | yes | parallel per-frame builds |
//! | `report` | with `cli` | the speed-against-error report (plotters, serde_json) |
//! | `obvhs` | with `cli` | the obvhs BVH baseline |
//! | `embree` | no | the Embree 3 baseline (links the system's libembree3) |
//! | `stats` | no | traversal counters |
//! | `force-scalar` | no | scalar lanes everywhere (same images) |

pub mod accel;
pub mod budget;
pub mod error;
pub mod geom;
pub mod io;
pub mod math;
pub mod render;
#[cfg(feature = "report")]
pub mod report;
pub mod scene;
pub mod simd;
pub mod verify;

pub use error::{Error, Result};
pub use glam;
