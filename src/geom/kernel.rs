//! Ray/triangle kernels as types, so that a structure is instantiated once per kernel and the
//! exact structures' hot loops carry no kernel branch: [`Watertight`] (Woop et al. 2013 with the
//! f64 fallback, the exact default), and two measured inexact knobs, [`MollerTrumbore`]
//! (Möller–Trumbore 1997, not watertight) and [`WatertightNoFallback`] (the f32 watertight test
//! without the f64 recomputation of zero edge functions, so a ray exactly on a shared edge can
//! be counted inside both triangles or neither).

use super::{moller, watertight, TriHit};
use crate::math::Ray;
use glam::Vec3A;

/// A ray/triangle kernel: per-ray precomputation, then one test per triangle.
pub trait TriKernel: Copy + Default + Send + Sync + 'static {
    /// Per-ray precomputation (carries the current `t_max`).
    type Pre: Copy;
    /// Suffix of the structure's report name (`""` for the exact kernel).
    const SUFFIX: &'static str;
    /// True for the exact (watertight with fallback) kernel.
    const EXACT: bool;
    /// Precomputes `ray`.
    fn pre(ray: &Ray) -> Self::Pre;
    /// Shrinks the ray's far end to `t`.
    fn set_t_max(pre: &mut Self::Pre, t: f32);
    /// The hit of triangle `(v0, v1, v2)` in the ray's `[t_min, t_max]`.
    fn intersect(pre: &Self::Pre, v0: Vec3A, v1: Vec3A, v2: Vec3A) -> Option<TriHit>;
}

/// The watertight f32 kernel with the f64 fallback ([`watertight::intersect_f32`]).
#[derive(Clone, Copy, Debug, Default)]
pub struct Watertight;

/// Möller–Trumbore ([`moller::intersect`]).
#[derive(Clone, Copy, Debug, Default)]
pub struct MollerTrumbore;

/// The watertight f32 kernel without its f64 fallback
/// (`watertight::intersect_f32_no_fallback`).
#[derive(Clone, Copy, Debug, Default)]
pub struct WatertightNoFallback;

impl TriKernel for Watertight {
    type Pre = watertight::RayPre;
    const SUFFIX: &'static str = "";
    const EXACT: bool = true;
    #[inline]
    fn pre(ray: &Ray) -> Self::Pre {
        watertight::RayPre::new(ray)
    }
    #[inline]
    fn set_t_max(pre: &mut Self::Pre, t: f32) {
        pre.t_max = t;
    }
    #[inline]
    fn intersect(pre: &Self::Pre, v0: Vec3A, v1: Vec3A, v2: Vec3A) -> Option<TriHit> {
        watertight::intersect_f32(pre, v0, v1, v2)
    }
}

impl TriKernel for MollerTrumbore {
    type Pre = Ray;
    const SUFFIX: &'static str = "-mt";
    const EXACT: bool = false;
    #[inline]
    fn pre(ray: &Ray) -> Self::Pre {
        *ray
    }
    #[inline]
    fn set_t_max(pre: &mut Self::Pre, t: f32) {
        pre.t_max = t;
    }
    #[inline]
    fn intersect(pre: &Self::Pre, v0: Vec3A, v1: Vec3A, v2: Vec3A) -> Option<TriHit> {
        moller::intersect(pre, v0, v1, v2)
    }
}

impl TriKernel for WatertightNoFallback {
    type Pre = watertight::RayPre;
    const SUFFIX: &'static str = "-nofallback";
    const EXACT: bool = false;
    #[inline]
    fn pre(ray: &Ray) -> Self::Pre {
        watertight::RayPre::new(ray)
    }
    #[inline]
    fn set_t_max(pre: &mut Self::Pre, t: f32) {
        pre.t_max = t;
    }
    #[inline]
    fn intersect(pre: &Self::Pre, v0: Vec3A, v1: Vec3A, v2: Vec3A) -> Option<TriHit> {
        watertight::intersect_f32_no_fallback(pre, v0, v1, v2)
    }
}
