//! Which candidate hits are part of the surface: back faces of single-sided materials
//! (glTF 2.0 §3.9.6 `doubleSided: false`) and masked-out points of `alphaMode: MASK` materials
//! (§3.9.5) are not, and a ray passes through them. Every structure and the f64 reference ask
//! the same two questions, computed in f64 from the ray and the triangle's f32 vertices, so the
//! same input bits give the same answer everywhere (docs/culling.md):
//!
//! - **side**: the triangle faces the ray when `d · ((v1 − v0) × (v2 − v0)) < 0` (a
//!   counter-clockwise winding faces the viewer, glTF §3.7.2.1);
//! - **alpha**: barycentrics recomputed in f64 from the watertight edge functions (the
//!   reference's `b1 = v / det`, `b2 = w / det`), rounded to f32, give the base colour's alpha
//!   `factor.a · COLOR_0.a · texture.a` (the sampler's wrap and filter), kept when `≥ cutoff`.
//!
//! A kernel's own (f32) barycentrics are never used for the decision. The flags are derived
//! once per scene from its materials ([`HitFilter::of_scene`]) and shared by every frame; a
//! scene without single-sided or masked materials carries none, and its structures pay one
//! branch per candidate hit.

use super::{AlphaMode, Appearance, MeshRange, Scene};
use crate::geom::watertight::{edges64, RayPre64};
use crate::math::Ray;
use glam::Vec3A;
use std::sync::Arc;

/// The triangle's material is single-sided: its back face is not hit.
pub(crate) const SINGLE_SIDED: u8 = 1;
/// The triangle's material is alpha-masked: a point below the cutoff is not hit.
pub(crate) const MASKED: u8 = 2;

/// Per-triangle side and alpha flags of a frame's triangles, with what the alpha test reads.
#[derive(Clone, Debug)]
pub(crate) struct HitFilter {
    /// Flags of every triangle of the frame that carries the filter.
    flags: Arc<[u8]>,
    /// The scene triangle of each frame triangle (a part of a two-level structure); `None`:
    /// the frame's triangles are the scene's.
    scene_tri: Option<Arc<[u32]>>,
    /// The scene's triangles (vertex ids of the texture coordinates and colours).
    triangles: Arc<[[u32; 3]]>,
    /// The scene's mesh ranges.
    mesh_of: Arc<[MeshRange]>,
    /// The scene's appearance.
    appearance: Arc<Appearance>,
}

/// True when `ray` sees the front (counter-clockwise) face of triangle `v0 v1 v2`, in f64.
#[inline]
pub(crate) fn front_facing(dir: Vec3A, [v0, v1, v2]: [Vec3A; 3]) -> bool {
    let (a, b, c) = (v0.as_dvec3(), v1.as_dvec3(), v2.as_dvec3());
    dir.as_dvec3().dot((b - a).cross(c - a)) < 0.0
}

/// The f64 barycentrics `(b1, b2)` of `ray` on triangle `v`, as the reference computes them
/// (`(0, 0)` when the edge functions sum to zero).
fn barycentrics64(origin: Vec3A, dir: Vec3A, v: [Vec3A; 3]) -> (f64, f64) {
    let p = RayPre64::new(&Ray::new(origin, dir));
    let (u, vv, w, ..) = edges64(&p, v[0], v[1], v[2]);
    let det = u + vv + w;
    if det == 0.0 || !det.is_finite() {
        return (0.0, 0.0);
    }
    (vv / det, w / det)
}

impl HitFilter {
    /// The filter of `scene`'s triangles, or `None` when no mesh has a single-sided or masked
    /// material.
    pub(crate) fn of_scene(scene: &Scene) -> Option<Arc<HitFilter>> {
        let app = &scene.appearance;
        let mesh_flags: Vec<u8> = (0..scene.meshes.len() as u32)
            .map(|m| app.material_of(m).map_or(0, material_flags))
            .collect();
        if mesh_flags.iter().all(|&f| f == 0) {
            return None;
        }
        let mut flags = vec![0u8; scene.triangles.len()];
        for (mesh, &f) in scene.meshes.iter().zip(&mesh_flags) {
            let r = mesh.tris.start as usize..(mesh.tris.end as usize).min(flags.len());
            if let Some(s) = flags.get_mut(r) {
                s.fill(f);
            }
        }
        Some(Arc::new(HitFilter {
            flags: flags.into(),
            scene_tri: None,
            triangles: scene.triangles.clone(),
            mesh_of: scene.mesh_of.clone(),
            appearance: app.clone(),
        }))
    }

    /// The filter of a frame whose triangle `i` is this filter's triangle `ids[i]`, or `None`
    /// when none of them has a flag.
    pub(crate) fn subset(&self, ids: &[u32]) -> Option<Arc<HitFilter>> {
        let flags: Vec<u8> = ids.iter().map(|&i| self.flag(i)).collect();
        if flags.iter().all(|&f| f == 0) {
            return None;
        }
        let scene_tri: Vec<u32> = ids.iter().map(|&i| self.scene_tri(i)).collect();
        Some(Arc::new(HitFilter {
            flags: flags.into(),
            scene_tri: Some(scene_tri.into()),
            ..self.clone()
        }))
    }

    #[inline]
    fn flag(&self, tri: u32) -> u8 {
        self.flags.get(tri as usize).copied().unwrap_or(0)
    }

    #[inline]
    fn scene_tri(&self, tri: u32) -> u32 {
        self.scene_tri
            .as_ref()
            .map_or(tri, |m| m.get(tri as usize).copied().unwrap_or(tri))
    }

    /// True when the candidate hit of the ray `origin + t·dir` on frame triangle `tri` (vertices
    /// `v`, as the kernel tested them) is part of the surface.
    #[inline]
    pub(crate) fn accepts(&self, tri: u32, v: [Vec3A; 3], origin: Vec3A, dir: Vec3A) -> bool {
        let f = self.flag(tri);
        if f == 0 {
            return true;
        }
        if f & SINGLE_SIDED != 0 && !front_facing(dir, v) {
            return false;
        }
        f & MASKED == 0 || self.alpha_passes(tri, v, origin, dir)
    }

    /// The alpha test of a candidate hit on a masked triangle.
    fn alpha_passes(&self, tri: u32, v: [Vec3A; 3], origin: Vec3A, dir: Vec3A) -> bool {
        let s = self.scene_tri(tri);
        let Some(&verts) = self.triangles.get(s as usize) else {
            return true;
        };
        let i = self.mesh_of.partition_point(|r| r.first_tri <= s);
        let mesh = self.mesh_of.get(i.saturating_sub(1)).map_or(0, |r| r.mesh);
        let Some(AlphaMode::Mask(cutoff)) = self.appearance.material_of(mesh).map(|m| m.alpha)
        else {
            return true;
        };
        let (b1, b2) = barycentrics64(origin, dir, v);
        let a = self
            .appearance
            .base_color(mesh, verts, b1 as f32, b2 as f32)
            .map_or(1.0, |c| c[3]);
        a >= cutoff
    }

    /// Clears the bits of `lanes` whose candidate hit on triangle `tri` is not part of the
    /// surface; `ray(i)` gives lane `i`'s origin and direction.
    #[inline]
    pub(crate) fn keep_lanes(
        &self,
        tri: u32,
        v: [Vec3A; 3],
        mut lanes: u32,
        ray: impl Fn(usize) -> (Vec3A, Vec3A),
    ) -> u32 {
        if self.flag(tri) == 0 {
            return lanes;
        }
        let mut m = lanes;
        while m != 0 {
            let i = m.trailing_zeros() as usize;
            m &= m - 1;
            let (o, d) = ray(i);
            if !self.accepts(tri, v, o, d) {
                lanes &= !(1 << i);
            }
        }
        lanes
    }
}

/// The flags of a material.
fn material_flags(m: &super::Material) -> u8 {
    let side = if m.double_sided { 0 } else { SINGLE_SIDED };
    let mask = if matches!(m.alpha, AlphaMode::Mask(_)) {
        MASKED
    } else {
        0
    };
    side | mask
}

/// True when a candidate hit of the ray `origin + t·dir` on triangle `tri` of `frame` (vertices
/// `v`) is part of the surface: the one check every structure's scalar path makes.
#[inline]
pub(crate) fn accept_hit(
    frame: &super::Frame,
    tri: u32,
    v: [Vec3A; 3],
    origin: Vec3A,
    dir: Vec3A,
) -> bool {
    frame
        .hit_filter()
        .is_none_or(|f| f.accepts(tri, v, origin, dir))
}

/// [`HitFilter::keep_lanes`] of `frame`'s filter (all of `lanes` without one): the one check
/// every structure's packet path makes.
#[inline]
pub(crate) fn keep_lanes(
    frame: &super::Frame,
    tri: u32,
    v: [Vec3A; 3],
    lanes: u32,
    ray: impl Fn(usize) -> (Vec3A, Vec3A),
) -> u32 {
    match frame.hit_filter() {
        None => lanes,
        Some(f) => f.keep_lanes(tri, v, lanes, ray),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Counter-clockwise seen from +z faces a ray going −z; the opposite ray sees its back.
    #[test]
    fn front_facing_is_counter_clockwise() {
        let v = [Vec3A::ZERO, Vec3A::X, Vec3A::Y];
        assert!(front_facing(-Vec3A::Z, v));
        assert!(!front_facing(Vec3A::Z, v));
        assert!(!front_facing(Vec3A::X, v)); // in the plane: not the front
    }
}
