//! The full shading mode: per tile, the camera rays, then one shadow tile per light, then the
//! shading of [`light`](super::light), all in one task so the tile's hits stay in cache.
//!
//! **Shadow rays** of a point light `L` are a tile with the common origin `L` (what frustum
//! methods need): the ray of pixel `i` runs from `L` towards its hit point `pᵢ = e + tᵢ·dᵢ` with
//! the unnormalised direction `pᵢ − L`, so `pᵢ` is at `t = 1`, and the tile's range is
//! `[0, 1 + SHADOW_SLACK]`. A directional light's rays start `far` back along the light from
//! `pᵢ` (`far` = 4 frame diagonals) and reach `pᵢ` at `t = 1`.
//!
//! **The offset rule is exact**: no ray starts on the surface, so no ε offset of the origin is
//! needed and no surface shadows itself. The closest hit along the shadow ray decides: none, the
//! triangle `pᵢ` lies on, or a surface within `SHADOW_SLACK` of `pᵢ` (a neighbour at a shared
//! edge, a coincident copy) leave `pᵢ` lit; any other triangle before it shadows `pᵢ`. The rule
//! reads only closest hits, which every structure returns exactly like the reference, so the
//! shadows of every structure agree with the reference's ray by ray.

use super::light::{Light, Shading};
use super::{Renderer, Slot};
use crate::accel::{Accel, TileRays};
use crate::geom::geometric_normal;
use crate::math::{Hit, Ray};
use crate::scene::{CameraBasis, Frame, Scene};
use glam::Vec3A;

/// Relative range past the hit point that a shadow ray reaches, and within which a surface hit
/// near the point does not shadow it.
pub const SHADOW_SLACK: f32 = 1e-4;

/// What the full mode computes per pixel (tile-major in the renderer).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Shaded {
    pub(crate) color: [f32; 3],
    pub(crate) albedo: [f32; 3],
    pub(crate) normal: [f32; 3],
    /// Number of lights that reach the point.
    pub(crate) visible: f32,
    /// Texture coordinates.
    pub(crate) uv: [f32; 2],
}

/// Per-frame inputs of the tile task.
pub(crate) struct FrameShading<'a> {
    pub(crate) scene: &'a Scene,
    pub(crate) frame: &'a Frame,
    pub(crate) basis: CameraBasis,
    pub(crate) lights: Vec<Light>,
    pub(crate) ambient: f32,
    /// Shading normals of the frame's vertices (the file's, else area-weighted).
    pub(crate) normals: &'a [Vec3A],
    /// Distance a directional light's shadow rays start behind their point.
    pub(crate) far: f32,
}

/// True when the closest hit `h` of a shadow ray towards a point on triangle `src` leaves the
/// point lit (see the module docs).
#[inline]
pub(crate) fn lit_by(h: Option<Hit>, src: u32) -> bool {
    match h {
        None => true,
        Some(h) => h.tri == src || h.t >= 1.0 - SHADOW_SLACK,
    }
}

/// The unit direction towards `light` from `p`.
#[inline]
fn towards(light: &Light, p: Vec3A) -> Vec3A {
    match light.origin() {
        Some(position) => (position - p).normalize_or_zero(),
        None => (-light.direction()).normalize_or_zero(),
    }
}

/// Geometry of one camera hit needed by the shadow and shading passes.
#[derive(Clone, Copy)]
struct Surface {
    p: Vec3A,
    /// Unit geometric normal, on the viewer's side.
    ng: Vec3A,
}

impl FrameShading<'_> {
    /// The surface at camera hit `h` of the ray with direction `dir` from `origin` (`None`:
    /// the eye).
    fn surface(&self, h: &Hit, origin: Option<&Vec3A>, dir: Vec3A) -> Surface {
        let [a, b, c] = self.frame.tri(h.tri);
        let mut ng = geometric_normal(a, b, c);
        if ng.dot(dir) > 0.0 {
            ng = -ng;
        }
        Surface {
            p: origin.copied().unwrap_or(self.basis.eye) + dir * h.t,
            ng,
        }
    }

    /// True when `light` is on the viewer's side of the surface's plane (else it is dark and needs
    /// no shadow ray).
    fn faces(&self, s: &Surface, light: &Light) -> bool {
        s.ng.dot(towards(light, s.p)) > 0.0 && light.irradiance(s.p).iter().any(|&e| e > 0.0)
    }

    /// The interpolated vertex normal at `h`, turned to the viewer's side of the triangle.
    fn shading_normal(&self, h: &Hit, ng: Vec3A) -> Vec3A {
        let t = self.frame.triangles()[h.tri as usize];
        let n = |i: usize| self.normals.get(t[i] as usize).copied().unwrap_or(ng);
        let w = 1.0 - h.u - h.v;
        let mut ns = (n(0) * w + n(1) * h.u + n(2) * h.v).normalize_or(ng);
        if ns.dot(ng) < 0.0 {
            ns = -ns;
        }
        ns
    }
}

impl<A: Accel> Renderer<A> {
    /// Shadow rays of `light` for the tile whose camera hits are `hits` (directions `dirs`):
    /// sets bit `l` of `vis[i]` where the light reaches pixel `i`. Only pixels that hit and face
    /// the light cast a ray; their rays are packed in row-major order into rows of the tile's
    /// width, which keeps neighbours together for the frustum methods.
    pub(super) fn shadow_tile(
        accel: &A,
        fs: &FrameShading,
        slot: &mut Slot<A::Scratch>,
        (l, light): (usize, &Light),
        hits: &[Option<Hit>],
        width: u32,
        vis: &mut [u32],
    ) {
        slot.sdirs.clear();
        slot.active.clear();
        for (i, h) in hits.iter().enumerate() {
            let Some(h) = h else { continue };
            let s = fs.surface(h, slot.origins.get(i), slot.dirs[i]);
            if !fs.faces(&s, light) {
                continue;
            }
            slot.active.push(i as u32);
            slot.sdirs.push(match light.origin() {
                Some(position) => s.p - position,
                None => s.p,
            });
        }
        let m = slot.active.len();
        if m == 0 {
            return;
        }
        slot.shits.clear();
        slot.shits.resize(m, None);
        match light.origin() {
            Some(position) => {
                let tile = TileRays {
                    origin: position,
                    dirs: &slot.sdirs,
                    width: width.min(m as u32),
                    t_max: 1.0 + SHADOW_SLACK,
                };
                accel.trace_tile(fs.frame, &tile, &mut slot.shits, &mut slot.scratch);
            }
            None => {
                let d = light.direction().normalize_or_zero() * fs.far;
                for (o, &p) in slot.shits.iter_mut().zip(&slot.sdirs) {
                    let ray = Ray::new(p - d, d).with_range(0.0, 1.0 + SHADOW_SLACK);
                    *o = accel.intersect(fs.frame, &ray, &mut slot.scratch);
                }
            }
        }
        for (&i, &sh) in slot.active.iter().zip(&slot.shits) {
            if let Some(h) = hits[i as usize] {
                if lit_by(sh, h.tri) {
                    vis[i as usize] |= 1 << l;
                }
            }
        }
    }

    /// Shades the tile's pixels from their camera hits and light visibility bits (`rays`: the
    /// camera rays' origins, empty when they start at the eye, and directions).
    pub(super) fn shade_tile(
        fs: &FrameShading,
        (origins, dirs): (&[Vec3A], &[Vec3A]),
        hits: &[Option<Hit>],
        vis: &[u32],
        out: &mut [Shaded],
    ) {
        for (i, o) in out.iter_mut().enumerate().take(hits.len()) {
            let Some(h) = hits[i] else {
                *o = Shaded::default();
                continue;
            };
            let s = fs.surface(&h, origins.get(i), dirs[i]);
            let ns = fs.shading_normal(&h, s.ng);
            let app = fs.scene.appearance();
            let tri = fs.frame.triangles()[h.tri as usize];
            let albedo = match app.base_color(h.mesh, tri, h.u, h.v) {
                Some(c) => [c[0], c[1], c[2]],
                None => fs
                    .scene
                    .meshes()
                    .get(h.mesh as usize)
                    .map_or([0.8; 3], |m| m.color),
            };
            let emissive = app.material_of(h.mesh).map_or([0.0; 3], |m| m.emissive);
            let mut k = [fs.ambient; 3];
            let mut visible = 0.0;
            for (l, light) in fs.lights.iter().enumerate() {
                if vis[i] & (1 << l) != 0 {
                    visible += 1.0;
                    let cos = ns.dot(towards(light, s.p)).max(0.0);
                    let e = light.irradiance(s.p);
                    for c in 0..3 {
                        k[c] += e[c] * cos;
                    }
                }
            }
            *o = Shaded {
                color: [0, 1, 2].map(|c| albedo[c] * k[c] + emissive[c]),
                albedo,
                normal: ns.to_array(),
                visible,
                uv: app.uv_at(tri, h.u, h.v),
            };
        }
    }
}

/// The lights of the frame and the derived per-frame values.
pub(crate) fn frame_shading<'a>(
    scene: &'a Scene,
    frame: &'a Frame,
    basis: CameraBasis,
    shading: &Shading,
    normals: &'a [Vec3A],
) -> FrameShading<'a> {
    let camera = scene.camera().at(frame.time());
    let b = frame.bounds();
    let far = if b.is_valid() {
        4.0 * b.extent().length().max(f32::MIN_POSITIVE) + b.center().length()
    } else {
        1.0
    };
    FrameShading {
        scene,
        frame,
        basis,
        lights: shading.lights_for(scene, frame.time(), &camera),
        ambient: shading.ambient,
        normals,
        far,
    }
}
