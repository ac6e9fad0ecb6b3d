//! Möller–Trumbore ray/triangle intersection (Möller and Trumbore, JGT 2(1) 1997):
//! `t = (e2 · q) / (e1 · p)` with `p = d × e2`, `q = s × e1`, `s = o − v0`. Fast, but **not
//! watertight**: rays through shared edges can pass between two triangles (docs/algorithms.md T1/T2).
//! Offered as a measured knob against the watertight kernel, never as the default.

use super::TriHit;
use crate::math::Ray;
use glam::Vec3A;

/// Möller–Trumbore, both-sided, no epsilon on the determinant (only exact zero is rejected).
#[inline]
pub fn intersect(ray: &Ray, v0: Vec3A, v1: Vec3A, v2: Vec3A) -> Option<TriHit> {
    let e1 = v1 - v0;
    let e2 = v2 - v0;
    let p = ray.dir.cross(e2);
    let det = e1.dot(p);
    if det == 0.0 {
        return None;
    }
    let inv = 1.0 / det;
    let s = ray.origin - v0;
    let u = s.dot(p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = s.cross(e1);
    let v = ray.dir.dot(q) * inv;
    if !(v >= 0.0 && u + v <= 1.0) {
        return None;
    }
    let t = e2.dot(q) * inv;
    if !(t >= ray.t_min && t <= ray.t_max && t.is_finite()) {
        return None;
    }
    Some(TriHit { t, u, v })
}
