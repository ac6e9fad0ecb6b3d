//! Geometry kernels: ray/triangle tests, triangle/box tests, mesh validation.
//!
//! * [`watertight`]: Woop, Benthin and Wald, "Watertight Ray/Triangle Intersection", JCGT 2(1)
//!   2013, in f32 with the f64 fallback that recomputes all three edge functions, and in f64.
//! * [`moller`]: Möller–Trumbore (1997), not watertight: offered as a measured knob.
//! * [`kernel`]: the kernels as types ([`kernel::TriKernel`]), one instantiation per structure.
//! * [`tri_box`]: triangle–box overlap by separating axes (Akenine-Möller 2001; the grid's
//!   exact-overlap build).
//! * [`clip`]: a triangle's bounds clipped to a box (Sutherland–Hodgman 1974; the kd-tree's
//!   perfect splits).
//! * [`round`]: outward rounding from f64 to f32.

pub(crate) mod clip;
pub(crate) mod kernel;
pub(crate) mod moller;
pub(crate) mod round;
pub(crate) mod tri_box;
pub(crate) mod watertight;

use glam::Vec3A;

/// A triangle hit: distance and the barycentric weights of vertices 1 and 2.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriHit {
    /// Distance along the ray.
    pub t: f32,
    /// Barycentric weight of vertex 1.
    pub u: f32,
    /// Barycentric weight of vertex 2.
    pub v: f32,
}

impl TriHit {
    /// The [`Hit`](crate::math::Hit) of triangle `tri` of mesh `mesh`.
    #[inline]
    pub fn hit(self, tri: u32, mesh: u32) -> crate::math::Hit {
        crate::math::Hit {
            t: self.t,
            tri,
            mesh,
            u: self.u,
            v: self.v,
        }
    }
}

/// The geometric normal `(v1 − v0) × (v2 − v0)`, normalised (zero for a degenerate triangle).
#[inline]
pub fn geometric_normal(v0: Vec3A, v1: Vec3A, v2: Vec3A) -> Vec3A {
    (v1 - v0).cross(v2 - v0).normalize_or_zero()
}

/// True when the triangle has zero area in exact arithmetic, or a vertex that is not finite.
///
/// The cross product `(v1 − v0) × (v2 − v0)` is evaluated in f64, where the differences of f32
/// values (of similar magnitude) and their products are exact, so a zero result means the three
/// points are collinear. Such triangles never count as hit by any structure: the f64 reference
/// and the brute force skip them, and builders leave them out, because a rounded shear can give
/// them a tiny non-zero determinant.
#[inline]
pub fn is_degenerate(v0: Vec3A, v1: Vec3A, v2: Vec3A) -> bool {
    // `x · 0` is ±0 for finite `x` and NaN for ±inf or NaN: one test for all nine coordinates.
    if v0 * 0.0 + v1 * 0.0 + v2 * 0.0 != Vec3A::ZERO {
        return true;
    }
    let (a, b, c) = (v0.as_dvec3(), v1.as_dvec3(), v2.as_dvec3());
    (b - a).cross(c - a) == glam::DVec3::ZERO
}
