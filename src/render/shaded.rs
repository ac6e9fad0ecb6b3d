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
//! shadows of every structure agree with the reference's ray by ray. A tile's shadow rays are
//! packed row-major into rows of the tile's width, the last row padded with copies of its last
//! ray (whose answers are not read), so every ray goes through the structure's packet path.
//! Structures that answer by occlusion ([`Accel::occlusion_shadows`]: the Embree baselines)
//! shadow the point when anything lies on `t ∈ [0, 1 − SHADOW_SLACK]`.
//!
//! **Per pixel**, the surface (hit point, geometric normal) is computed once and read by every
//! light and the shading; materials and textures are looked up once per mesh and frame.

use super::light::{Light, Shading};
use super::{Renderer, Slot};
use crate::accel::{Accel, TileRays};
use crate::geom::geometric_normal;
use crate::math::{Hit, Ray};
use crate::scene::{CameraBasis, Frame, Material, Scene, Texture};
use glam::Vec3A;

/// Relative range past the hit point that a shadow ray reaches, and within which a surface hit
/// near the point does not shadow it.
pub const SHADOW_SLACK: f32 = 1e-4;

/// The full mode's channels beyond colour and depth, per pixel (tile-major in the renderer;
/// computed only when one of them is asked for).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Extra {
    pub(crate) albedo: [f32; 3],
    pub(crate) normal: [f32; 3],
    /// Number of lights that reach the point.
    pub(crate) visible: f32,
    /// Texture coordinates.
    pub(crate) uv: [f32; 2],
}

/// A tile's outputs of the shading pass: its slices of the renderer's tile-major buffers.
pub(super) struct TileOut<'a> {
    /// Linear RGBA (the background on misses).
    pub(super) color: &'a mut [[f32; 4]],
    /// Distance along the ray (`t·|d|`), when the depth channel is asked for (else empty).
    pub(super) depth: &'a mut [f32],
    /// The other channels, when asked for (else empty).
    pub(super) extra: &'a mut [Extra],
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
    /// Distance a directional light's shadow rays start behind their point (1 without
    /// directional lights).
    pub(crate) far: f32,
    /// Per mesh: material, texture and colour.
    pub(crate) meshes: Vec<MeshShade<'a>>,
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

/// Geometry of one camera hit needed by the shadow and shading passes (computed once per pixel
/// into the thread's slot; zero on misses).
#[derive(Clone, Copy, Default)]
pub(super) struct Surface {
    p: Vec3A,
    /// Unit geometric normal, on the viewer's side.
    ng: Vec3A,
}

/// What the shading pass reads per mesh, looked up once per frame: the material, its base
/// colour texture, and the mesh's own colour for meshes without a material.
#[derive(Clone, Copy)]
pub(crate) struct MeshShade<'a> {
    material: Option<&'a Material>,
    texture: Option<&'a Texture>,
    color: [f32; 3],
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
            if h.is_none() {
                continue;
            }
            let s = slot.surf[i];
            if !fs.faces(&s, light) {
                continue;
            }
            slot.active.push(i as u32);
            slot.sdirs.push(match light.origin() {
                Some(position) => s.p - position,
                None => s.p,
            });
        }
        if slot.active.is_empty() {
            return;
        }
        // Full rows only: the last row is padded with copies of the last ray (their answers are
        // not read), so no ray falls to a structure's one-ray path.
        let width = width.min(slot.active.len() as u32).max(1);
        let full = slot.sdirs.len().div_ceil(width as usize) * width as usize;
        if let Some(&last) = slot.sdirs.last() {
            slot.sdirs.resize(full, last);
        }
        Self::trace_shadows(accel, fs, slot, light, hits, width);
        for (&i, &lit) in slot.active.iter().zip(&slot.slit) {
            if lit {
                vis[i as usize] |= 1 << l;
            }
        }
    }

    /// Traces the shadow rays gathered in the slot (`sdirs`, for the pixels `active`) and sets
    /// `slot.slit[k]` where the light reaches the point of ray `k`: by closest hits and the exact
    /// rule (see the module docs), or, for structures that answer by occlusion
    /// ([`Accel::occlusion_shadows`]: Embree), by "nothing over `t ∈ [0, 1 − SHADOW_SLACK]`".
    fn trace_shadows(
        accel: &A,
        fs: &FrameShading,
        slot: &mut Slot<A::Scratch>,
        light: &Light,
        hits: &[Option<Hit>],
        width: u32,
    ) {
        let (m, padded) = (slot.active.len(), slot.sdirs.len());
        let any = accel.occlusion_shadows();
        let t_max = if any {
            1.0 - SHADOW_SLACK
        } else {
            1.0 + SHADOW_SLACK
        };
        let src = |k: usize| hits[slot.active[k] as usize].map_or(u32::MAX, |h| h.tri);
        slot.slit.clear();
        slot.slit.resize(padded, false);
        match (light.origin(), any) {
            (Some(position), true) => {
                let tile = TileRays {
                    origin: position,
                    dirs: &slot.sdirs,
                    width,
                    t_max,
                };
                accel.occluded_tile(fs.frame, &tile, &mut slot.slit, &mut slot.scratch);
                slot.slit.iter_mut().for_each(|b| *b = !*b);
            }
            (Some(position), false) => {
                let tile = TileRays {
                    origin: position,
                    dirs: &slot.sdirs,
                    width,
                    t_max,
                };
                slot.shits.clear();
                slot.shits.resize(padded, None);
                accel.trace_tile(fs.frame, &tile, &mut slot.shits, &mut slot.scratch);
                for k in 0..m {
                    slot.slit[k] = lit_by(slot.shits[k], src(k));
                }
            }
            (None, _) => {
                let d = light.direction().normalize_or_zero() * fs.far;
                for k in 0..m {
                    let ray = Ray::new(slot.sdirs[k] - d, d).with_range(0.0, t_max);
                    slot.slit[k] = if any {
                        !accel.occluded(fs.frame, &ray, &mut slot.scratch)
                    } else {
                        lit_by(accel.intersect(fs.frame, &ray, &mut slot.scratch), src(k))
                    };
                }
            }
        }
    }

    /// The surface of every camera hit of the tile into the slot (`slot.dirs` hold the rays'
    /// directions, `slot.origins` their origins, empty when they start at the eye).
    pub(super) fn surfaces(fs: &FrameShading, slot: &mut Slot<A::Scratch>, hits: &[Option<Hit>]) {
        slot.surf.clear();
        let (origins, dirs) = (&slot.origins, &slot.dirs);
        slot.surf
            .extend(hits.iter().zip(dirs).enumerate().map(|(i, (h, &d))| {
                h.map_or(Surface::default(), |h| fs.surface(&h, origins.get(i), d))
            }));
    }

    /// Shades the tile's pixels from their camera hits, surfaces and light visibility bits
    /// (`dirs`: the camera rays) into `out`.
    pub(super) fn shade_tile(
        fs: &FrameShading,
        (dirs, surf): (&[Vec3A], &[Surface]),
        hits: &[Option<Hit>],
        vis: &[u32],
        out: TileOut,
    ) {
        let app = fs.scene.appearance();
        let fallback = MeshShade {
            material: None,
            texture: None,
            color: [0.8; 3],
        };
        for (i, h) in hits.iter().enumerate() {
            let Some(h) = *h else {
                out.color[i] = super::film::BACKGROUND;
                if let Some(d) = out.depth.get_mut(i) {
                    *d = f32::INFINITY;
                }
                if let Some(e) = out.extra.get_mut(i) {
                    *e = Extra::default();
                }
                continue;
            };
            let s = surf[i];
            let ns = fs.shading_normal(&h, s.ng);
            let ms = fs.meshes.get(h.mesh as usize).unwrap_or(&fallback);
            let tri = fs.frame.triangles()[h.tri as usize];
            let uv = app.uv_at(tri, h.u, h.v);
            let (albedo, emissive) = match ms.material {
                Some(m) => {
                    let c = app.base_color_with(m, ms.texture, tri, h.u, h.v, uv);
                    ([c[0], c[1], c[2]], m.emissive)
                }
                None => (ms.color, [0.0; 3]),
            };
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
            let c = [0, 1, 2].map(|c| albedo[c] * k[c] + emissive[c]);
            out.color[i] = [c[0], c[1], c[2], 1.0];
            if let Some(d) = out.depth.get_mut(i) {
                *d = h.t * dirs[i].length();
            }
            if let Some(e) = out.extra.get_mut(i) {
                *e = Extra {
                    albedo,
                    normal: ns.to_array(),
                    visible,
                    uv,
                };
            }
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
    let lights = shading.lights_for(scene, frame.time(), &camera);
    // The frame's bounds cost a pass over every triangle: only directional lights need them.
    let far = if lights.iter().any(|l| l.origin().is_none()) {
        let b = frame.bounds();
        if b.is_valid() {
            4.0 * b.extent().length().max(f32::MIN_POSITIVE) + b.center().length()
        } else {
            1.0
        }
    } else {
        1.0
    };
    let app = scene.appearance();
    let meshes = (0..scene.meshes().len())
        .map(|m| {
            let material = app.material_of(m as u32);
            MeshShade {
                material,
                texture: material
                    .and_then(|m| m.base_texture)
                    .and_then(|r| app.textures.get(r.texture as usize)),
                color: scene.meshes()[m].color,
            }
        })
        .collect();
    FrameShading {
        scene,
        frame,
        basis,
        lights,
        ambient: shading.ambient,
        normals,
        far,
        meshes,
    }
}
