//! Watertight ray/triangle intersection (Woop, Benthin, Wald, JCGT 2(1):65–82, 2013).
//!
//! The ray is translated to the origin, sheared and scaled so that it runs along +z; the triangle's
//! vertices are transformed alike and the 2D edge functions
//! `U = Cx·By − Cy·Bx`, `V = Ax·Cy − Ay·Cx`, `W = Bx·Ay − By·Ax`
//! decide inside/outside. Adjacent triangles evaluate a shared edge from bit-identical sheared
//! vertices, so their signs are consistent and no ray passes between them. When any edge function
//! is exactly zero all three are recomputed in f64, where the products of f32 values are exact.
//!
//! **t range policy**: a hit counts when `t_min <= t <= t_max` (both inclusive) and `t` is finite.
//! Both-sided: back faces hit too. Degenerate triangles (`U + V + W == 0`) never hit; NaN or
//! infinite vertices never hit (every comparison with NaN is false).

use super::TriHit;
use crate::math::Ray;
use glam::{DVec3, Vec3A};

/// Per-ray precomputation of the watertight test: the dominant axis `kz`, the two others
/// (swapped to keep the winding when `d[kz] < 0`) and the shear constants.
#[derive(Clone, Copy, Debug)]
pub struct RayPre {
    /// Ray origin.
    pub org: Vec3A,
    /// First axis of the ray's shear frame.
    pub kx: usize,
    /// Second axis of the ray's shear frame.
    pub ky: usize,
    /// The direction's dominant axis.
    pub kz: usize,
    /// Shear `-d[kx]/d[kz]`.
    pub sx: f32,
    /// Shear `-d[ky]/d[kz]`.
    pub sy: f32,
    /// Scale `1/d[kz]`.
    pub sz: f32,
    /// Near end of the ray's range.
    pub t_min: f32,
    /// Far end of the ray's range.
    pub t_max: f32,
}

/// The axis of largest |d| (ties: the lower axis), and the two others in winding order.
#[inline]
pub(crate) fn axes(d: [f64; 3]) -> (usize, usize, usize) {
    let a = [d[0].abs(), d[1].abs(), d[2].abs()];
    let kz = if a[0] >= a[1] && a[0] >= a[2] {
        0
    } else if a[1] >= a[2] {
        1
    } else {
        2
    };
    let mut kx = (kz + 1) % 3;
    let mut ky = (kx + 1) % 3;
    if d[kz] < 0.0 {
        std::mem::swap(&mut kx, &mut ky);
    }
    (kx, ky, kz)
}

impl RayPre {
    /// Precomputes the shear for `ray`.
    #[inline]
    pub fn new(ray: &Ray) -> Self {
        let d = ray.dir;
        let (kx, ky, kz) = axes([d.x as f64, d.y as f64, d.z as f64]);
        let dz = d[kz];
        Self {
            org: ray.origin,
            kx,
            ky,
            kz,
            sx: d[kx] / dz,
            sy: d[ky] / dz,
            sz: 1.0 / dz,
            t_min: ray.t_min,
            t_max: ray.t_max,
        }
    }
}

/// The f32 watertight test with the f64 fallback. Returns the hit in `[t_min, t_max]`.
#[inline]
pub fn intersect_f32(p: &RayPre, v0: Vec3A, v1: Vec3A, v2: Vec3A) -> Option<TriHit> {
    let a = v0 - p.org;
    let b = v1 - p.org;
    let c = v2 - p.org;
    let (kx, ky, kz) = (p.kx, p.ky, p.kz);
    let ax = a[kx] - p.sx * a[kz];
    let ay = a[ky] - p.sy * a[kz];
    let bx = b[kx] - p.sx * b[kz];
    let by = b[ky] - p.sy * b[kz];
    let cx = c[kx] - p.sx * c[kz];
    let cy = c[ky] - p.sy * c[kz];
    let mut u = cx * by - cy * bx;
    let mut v = ax * cy - ay * cx;
    let mut w = bx * ay - by * ax;
    if u == 0.0 || v == 0.0 || w == 0.0 {
        (u, v, w) = edge_functions_f64(ax, ay, bx, by, cx, cy);
    }
    finish(p, u, v, w, a[kz], b[kz], c[kz])
}

/// The f32 watertight test **without** the f64 fallback: an inexact knob measured by the report
/// (an edge function that rounds to exactly zero keeps that value, so a ray on a shared edge can
/// be inside both triangles or neither).
#[inline]
pub(crate) fn intersect_f32_no_fallback(
    p: &RayPre,
    v0: Vec3A,
    v1: Vec3A,
    v2: Vec3A,
) -> Option<TriHit> {
    let a = v0 - p.org;
    let b = v1 - p.org;
    let c = v2 - p.org;
    let (kx, ky, kz) = (p.kx, p.ky, p.kz);
    let ax = a[kx] - p.sx * a[kz];
    let ay = a[ky] - p.sy * a[kz];
    let bx = b[kx] - p.sx * b[kz];
    let by = b[ky] - p.sy * b[kz];
    let cx = c[kx] - p.sx * c[kz];
    let cy = c[ky] - p.sy * c[kz];
    let u = cx * by - cy * bx;
    let v = ax * cy - ay * cx;
    let w = bx * ay - by * ax;
    finish(p, u, v, w, a[kz], b[kz], c[kz])
}

/// The three edge functions recomputed in f64 (products of f32 values are exact there), then
/// rounded back to f32. Shared by the scalar kernel and the SIMD fallback lanes, so both agree
/// bit for bit.
#[inline]
pub(crate) fn edge_functions_f64(
    ax: f32,
    ay: f32,
    bx: f32,
    by: f32,
    cx: f32,
    cy: f32,
) -> (f32, f32, f32) {
    let (ax, ay, bx, by, cx, cy) = (
        ax as f64, ay as f64, bx as f64, by as f64, cx as f64, cy as f64,
    );
    (
        (cx * by - cy * bx) as f32,
        (ax * cy - ay * cx) as f32,
        (bx * ay - by * ax) as f32,
    )
}

#[inline]
fn finish(p: &RayPre, u: f32, v: f32, w: f32, az: f32, bz: f32, cz: f32) -> Option<TriHit> {
    if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
        return None;
    }
    let det = u + v + w;
    if det == 0.0 {
        return None;
    }
    let t_scaled = u * (p.sz * az) + v * (p.sz * bz) + w * (p.sz * cz);
    let rcp = 1.0 / det;
    let t = t_scaled * rcp;
    if !(t >= p.t_min && t <= p.t_max && t.is_finite()) {
        return None;
    }
    let (bu, bv) = (v * rcp, w * rcp);
    if !(bu + bv).is_finite() {
        return None;
    }
    Some(TriHit { t, u: bu, v: bv })
}

/// Per-ray precomputation of the f64 test.
#[derive(Clone, Copy, Debug)]
pub struct RayPre64 {
    /// Ray origin.
    pub org: DVec3,
    /// First axis of the ray's shear frame.
    pub kx: usize,
    /// Second axis of the ray's shear frame.
    pub ky: usize,
    /// The direction's dominant axis.
    pub kz: usize,
    /// Shear `-d[kx]/d[kz]`.
    pub sx: f64,
    /// Shear `-d[ky]/d[kz]`.
    pub sy: f64,
    /// Scale `1/d[kz]`.
    pub sz: f64,
    /// Near end of the ray's range.
    pub t_min: f64,
    /// Far end of the ray's range.
    pub t_max: f64,
}

impl RayPre64 {
    /// Precomputes the shear for `ray` in f64.
    pub fn new(ray: &Ray) -> Self {
        let d = ray.dir.as_dvec3();
        let (kx, ky, kz) = axes(d.to_array());
        Self {
            org: ray.origin.as_dvec3(),
            kx,
            ky,
            kz,
            sx: d[kx] / d[kz],
            sy: d[ky] / d[kz],
            sz: 1.0 / d[kz],
            t_min: ray.t_min as f64,
            t_max: ray.t_max as f64,
        }
    }
}

/// A hit of the f64 test: distance and barycentrics in f64.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriHit64 {
    /// Distance along the ray.
    pub t: f64,
    /// Barycentric weight of vertex 0.
    pub b0: f64,
    /// Barycentric weight of vertex 1.
    pub b1: f64,
    /// Barycentric weight of vertex 2.
    pub b2: f64,
}

/// Signed barycentric weights of the ray's crossing of the triangle's plane, in f64, normalised
/// so that they sum to 1 (`None` when the ray is parallel to the plane or the triangle is
/// degenerate). Used to measure how far a ray passes from a triangle's edges.
pub(crate) fn barycentrics_f64(p: &RayPre64, v0: Vec3A, v1: Vec3A, v2: Vec3A) -> Option<[f64; 3]> {
    let (u, v, w, _, _, _) = edges64(p, v0, v1, v2);
    let det = u + v + w;
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    Some([u / det, v / det, w / det])
}

/// The f64 edge functions `(u, v, w)` of the triangle in the ray's shear frame, and the sheared
/// vertex depths `(az, bz, cz)`.
#[inline]
pub(crate) fn edges64(
    p: &RayPre64,
    v0: Vec3A,
    v1: Vec3A,
    v2: Vec3A,
) -> (f64, f64, f64, f64, f64, f64) {
    let a = v0.as_dvec3() - p.org;
    let b = v1.as_dvec3() - p.org;
    let c = v2.as_dvec3() - p.org;
    let (kx, ky, kz) = (p.kx, p.ky, p.kz);
    let ax = a[kx] - p.sx * a[kz];
    let ay = a[ky] - p.sy * a[kz];
    let bx = b[kx] - p.sx * b[kz];
    let by = b[ky] - p.sy * b[kz];
    let cx = c[kx] - p.sx * c[kz];
    let cy = c[ky] - p.sy * c[kz];
    (
        cx * by - cy * bx,
        ax * cy - ay * cx,
        bx * ay - by * ax,
        a[kz],
        b[kz],
        c[kz],
    )
}

/// The watertight test carried out entirely in f64: the reference kernel.
#[inline]
pub fn intersect_f64(p: &RayPre64, v0: Vec3A, v1: Vec3A, v2: Vec3A) -> Option<TriHit64> {
    let (u, v, w, az, bz, cz) = edges64(p, v0, v1, v2);
    if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
        return None;
    }
    let det = u + v + w;
    if det == 0.0 {
        return None;
    }
    let t = (u * az + v * bz + w * cz) * p.sz / det;
    if !(t >= p.t_min && t <= p.t_max && t.is_finite()) {
        return None;
    }
    let (b0, b1, b2) = (u / det, v / det, w / det);
    if !(b0 + b1 + b2).is_finite() {
        return None;
    }
    Some(TriHit64 { t, b0, b1, b2 })
}
