//! SIMD lane types, ray packets and frustum classification. All `std::arch` code of the crate
//! lives in this module; other modules see only the safe types re-exported here.
//!
//! * [`F32x4`] / [`M32x4`]: four f32 lanes and a four-lane mask. Backend (see [`BACKEND`]):
//!   SSE2 on x86_64 (the baseline; `blendvps` when compiled with SSE4.1), NEON on aarch64, and
//!   the portable [`scalar`] implementation elsewhere and under feature `force-scalar`. The
//!   [`scalar`] types are always compiled and are the *scalar twin* every backend is tested
//!   against bit for bit.
//! * **NaN / zero semantics of `min`/`max`** (all backends): `a.min(b) = if a < b { a } else
//!   { b }`, `a.max(b) = if a > b { a } else { b }` (SSE `minps`/`maxps`): when either operand
//!   is NaN, or both are zeros, the result is `b`. Put the value that must survive (the running
//!   interval) second. `hmin`/`hmax` fold as `min(min(l0, l1), min(l2, l3))`.
//! * No FMA contraction anywhere: `a * b + c` rounds twice, as the scalar kernels do.
//! * [`Ray4`], [`slab4`], [`slab4_signs`], [`RayPre4`], [`intersect_tri4`]: packet slab and
//!   watertight triangle tests, equal lane by lane to the scalar kernels.
//! * [`RayN`] (`Ray8`, `Ray16`), [`slab_n`], [`intersect_tri_n`]: the same tests on `N` lanes,
//!   run on AVX-512F (16 per register) or AVX2 (8) when [`Isa::detect`] finds them (checked
//!   once at run time, cached), else as 4-lane chunks; identical bits on every ISA.
//! * [`Frustum`]: common-origin packet frustum with box / projected / split-plane / triangle
//!   classification.
//!
//! ```
//! use dynray::{Aabb, Ray, Ray4};
//! use dynray::kernels::{intersect_tri4, slab4, F32x4, Frustum, RayPre4};
//! use glam::Vec3A;
//!
//! let o = Vec3A::new(0.5, 0.5, -1.0);
//! let dirs = [
//!     Vec3A::new(0.0, 0.0, 1.0),
//!     Vec3A::new(0.1, 0.0, 1.0),
//!     Vec3A::new(0.0, 0.1, 1.0),
//!     Vec3A::new(0.1, 0.1, 1.0),
//! ];
//! let rays = Ray4::from_rays(&dirs.map(|d| Ray::new(o, d)));
//! let unit = Aabb::new(Vec3A::ZERO, Vec3A::ONE);
//! let (hit, t_near, _t_far) = slab4(&rays, &unit, rays.t_max4());
//! assert!(hit.all());
//! assert_eq!(t_near.lane(0), 1.0);
//!
//! let pre = RayPre4::new(&rays);
//! let (v0, v1, v2) = (Vec3A::new(0.0, 0.0, 0.0), Vec3A::new(2.0, 0.0, 0.0), Vec3A::new(0.0, 2.0, 0.0));
//! let (hit, t, _u, _v) = intersect_tri4(&pre, v0, v1, v2, F32x4::splat(f32::INFINITY));
//! assert_eq!(hit.bitmask(), 0b1111);
//! assert_eq!(t.lane(0), 1.0);
//!
//! let f = Frustum::from_rays(o, &dirs).unwrap();
//! assert!(!f.cull_box(&unit));
//! assert!(f.cull_box(&Aabb::new(Vec3A::splat(5.0), Vec3A::splat(6.0))));
//! ```

mod affine;
mod coherent;
mod frustum;
mod ray4;
pub mod scalar;
mod shear;
mod wide;

#[cfg(all(target_arch = "aarch64", not(feature = "force-scalar")))]
mod neon;
#[cfg(all(target_arch = "x86_64", not(feature = "force-scalar")))]
mod sse;

#[cfg(all(target_arch = "aarch64", not(feature = "force-scalar")))]
pub use neon::{F32x4, M32x4};
#[cfg(not(any(
    all(target_arch = "x86_64", not(feature = "force-scalar")),
    all(target_arch = "aarch64", not(feature = "force-scalar"))
)))]
pub use scalar::{F32x4, M32x4};
#[cfg(all(target_arch = "x86_64", not(feature = "force-scalar")))]
pub use sse::{F32x4, M32x4};

pub(crate) use affine::{transform_dir, transform_dirs16};
pub(crate) use coherent::{CoPre16, CoRays16, CO_LANES};
pub use frustum::Frustum;
pub use ray4::{
    dirs_soa, intersect_tri4, intersect_tri4_permuted, intersect_tri4_shared, slab4, slab4_signs,
    PacketSigns, PermutedTri, Ray4, RayPre4, SharedTri,
};
pub use wide::{
    intersect_tri_n, intersect_tri_n_isa, slab_n, slab_n_isa, Isa, Ray16, Ray8, RayN, RayPreN,
    SlabN, TriN,
};

/// The backend of [`F32x4`]/[`M32x4`] in this build: `"sse2"`, `"sse4.1"`, `"neon"` or
/// `"scalar"`.
pub const BACKEND: &str = if cfg!(all(target_arch = "x86_64", not(feature = "force-scalar"))) {
    if cfg!(target_feature = "sse4.1") {
        "sse4.1"
    } else {
        "sse2"
    }
} else if cfg!(all(target_arch = "aarch64", not(feature = "force-scalar"))) {
    "neon"
} else {
    "scalar"
};
