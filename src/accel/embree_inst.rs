//! Embree 3's own two-level instancing for the partition `--accel auto` uses (the fair peer of
//! the two-level scene, issue #14): the static meshes in one child scene committed once, each
//! rigid shape in a child scene committed once (object-space vertices) and instanced per mesh
//! drawing it (`RTC_GEOMETRY_TYPE_INSTANCE`, `rtcSetGeometryTransform` per frame), the deforming
//! meshes in one child scene refitted per frame (`RTC_BUILD_QUALITY_REFIT`); the top-level scene
//! over the instances is rebuilt per frame. Rays: coherent `rtcIntersect16` in 4×4 blocks.
//!
//! Embree transforms the ray into each instance's object space and intersects the object-space
//! triangles there, with its own (not watertight) test: its hits differ from the f64 reference at
//! edges and where instances touch. The report classifies those disagreements like every
//! Embree row's (`docs/instances.md` says why dynray's own instances test in world space).

use super::{Accel, Counters, TileRays, UpdateStats};
use crate::error::{Error, Result};
use crate::math::{Hit, Ray};
use crate::scene::{Animation, Frame, MotionKind, Scene};
use embree3::{
    BufferUsage, BuildQuality, Device, Format, GeometryKind, Hit16, IntersectContext, Ray16,
    RayHit16, SceneFlags, ValidMask, ValidMaskN, INVALID_ID,
};
use glam::{Mat4, Vec3A};
use std::sync::Arc;

type EScene = embree3::Scene<'static>;

/// What a top-level instance holds: how its primitive ids map to the flat scene's triangles.
#[derive(Clone, Debug)]
enum Slot {
    /// Flat triangle id per primitive (the static and the deforming child scenes).
    Ids(Arc<[u32]>),
    /// A rigid instance: primitive `k` is flat triangle `first_tri + k`, drawn by `mesh`.
    Rigid { mesh: u32, first_tri: u32 },
}

/// Embree with instanced static and rigid meshes (see the module docs).
#[derive(Default)]
pub struct EmbreeInstanced {
    device: Option<Device>,
    top: Option<EScene>,
    /// Child scenes, kept alive beside the instances that reference them.
    children: Vec<EScene>,
    /// Per top-level geometry id.
    slots: Vec<Slot>,
    /// The deforming child scene (index into `children`) and its vertex ranges.
    deforming: Option<(usize, Vec<std::ops::Range<usize>>)>,
    /// Top-level geometry id of each rigid instance, and its scene mesh.
    rigid: Vec<(u32, usize)>,
    mats: Vec<Mat4>,
    anim: Option<Arc<dyn Animation>>,
    triangles: usize,
}

/// Mesh `m`'s triangles on its own `n` object-space vertices, if they index only those.
fn local_tris(scene: &Scene, m: usize, n: usize) -> Option<Vec<[u32; 3]>> {
    let mesh = scene.meshes().get(m)?;
    let v0 = mesh.verts.start;
    mesh.tris
        .clone()
        .map(|t| {
            let l = scene
                .triangles()
                .get(t as usize)?
                .map(|v| v.wrapping_sub(v0));
            l.iter().all(|&v| (v as usize) < n).then_some(l)
        })
        .collect()
}

fn err(what: &str, e: impl std::fmt::Debug) -> Error {
    Error::Unsupported(format!("embree: {what}: {e:?}"))
}

impl EmbreeInstanced {
    /// Builds the child scenes of `scene` (static and rigid committed once, deforming refitted
    /// per frame) and the top level at the scene's start.
    pub fn build(scene: &Scene) -> Result<EmbreeInstanced> {
        let device = Device::new().map_err(|e| err("creating the device", e))?;
        let mut top = device
            .create_scene()
            .map_err(|e| err("creating the scene", e))?;
        top.set_flags(SceneFlags::DYNAMIC);
        top.set_build_quality(BuildQuality::LOW);
        let frame = scene.frame();
        let mut me = EmbreeInstanced {
            mats: vec![Mat4::IDENTITY; scene.meshes().len()],
            anim: Some(scene.animation().clone()),
            triangles: scene.triangle_count(),
            ..EmbreeInstanced::default()
        };
        let has_mats = scene
            .animation()
            .mesh_transforms(scene.time_range().0, &mut me.mats);
        let (mut fixed, mut moving) = (Vec::new(), Vec::new());
        let mut shapes: Vec<(u32, usize)> = Vec::new();
        for m in 0..scene.meshes().len() {
            let kind = scene.mesh_motion(m).kind;
            let obj = scene.animation().object_positions(m);
            let local = obj.and_then(|o| local_tris(scene, m, o.len()));
            if let (MotionKind::Rigid, true, Some(obj), Some(tris)) = (kind, has_mats, obj, local) {
                let key = scene.mesh_motion(m).shape;
                let child = match shapes.iter().find(|s| s.0 == key) {
                    Some(&(_, c)) => c,
                    None => {
                        let c = me.child(&device, obj, &tris, BuildQuality::HIGH)?;
                        shapes.push((key, c));
                        c
                    }
                };
                let id = me.instance(
                    &device,
                    &mut top,
                    child,
                    Slot::Rigid {
                        mesh: m as u32,
                        first_tri: scene.meshes()[m].tris.start,
                    },
                )?;
                me.rigid.push((id, m));
            } else if kind.moves() {
                moving.push(m);
            } else {
                fixed.push(m);
            }
        }
        for (meshes, quality) in [(fixed, BuildQuality::HIGH), (moving, BuildQuality::REFIT)] {
            if meshes.is_empty() {
                continue;
            }
            let ids: Vec<u32> = meshes
                .iter()
                .flat_map(|&m| scene.meshes()[m].tris.clone())
                .collect();
            let tris: Vec<[u32; 3]> = ids.iter().map(|&t| scene.triangles()[t as usize]).collect();
            let c = me.child(&device, frame.positions(), &tris, quality)?;
            me.instance(&device, &mut top, c, Slot::Ids(ids.into()))?;
            if quality == BuildQuality::REFIT {
                let runs = meshes
                    .iter()
                    .map(|&m| {
                        let v = &scene.meshes()[m].verts;
                        v.start as usize..v.end as usize
                    })
                    .collect();
                me.deforming = Some((c, runs));
            }
        }
        top.commit();
        me.top = Some(top);
        me.device = Some(device);
        Ok(me)
    }

    /// A child scene over `positions` and `tris`, committed; returns its index.
    fn child(
        &mut self,
        device: &Device,
        positions: &[Vec3A],
        tris: &[[u32; 3]],
        quality: BuildQuality,
    ) -> Result<usize> {
        let mut s = device
            .create_scene()
            .map_err(|e| err("creating a child scene", e))?;
        if quality == BuildQuality::REFIT {
            s.set_flags(SceneFlags::DYNAMIC);
            s.set_build_quality(BuildQuality::LOW);
        }
        let mut g = device
            .create_geometry(GeometryKind::TRIANGLE)
            .map_err(|e| err("creating a geometry", e))?;
        g.set_build_quality(quality);
        {
            let mut vb = g
                .set_new_buffer::<[f32; 3]>(
                    BufferUsage::VERTEX,
                    0,
                    Format::FLOAT3,
                    12,
                    positions.len().max(1),
                )
                .map_err(|e| err("vertex buffer", e))?;
            for (d, p) in vb.iter_mut().zip(positions) {
                *d = p.to_array();
            }
        }
        {
            let mut ib = g
                .set_new_buffer::<[u32; 3]>(
                    BufferUsage::INDEX,
                    0,
                    Format::UINT3,
                    12,
                    tris.len().max(1),
                )
                .map_err(|e| err("index buffer", e))?;
            for (d, t) in ib.iter_mut().zip(tris) {
                *d = *t;
            }
        }
        let g = g.commit();
        s.attach_geometry(&g);
        s.commit();
        self.children.push(s);
        Ok(self.children.len() - 1)
    }

    /// An instance of child scene `child` in `top` with the identity transform; returns its id.
    fn instance(
        &mut self,
        device: &Device,
        top: &mut EScene,
        child: usize,
        slot: Slot,
    ) -> Result<u32> {
        let mut g = device
            .create_geometry(GeometryKind::INSTANCE)
            .map_err(|e| err("creating an instance", e))?;
        g.set_instanced_scene(&self.children[child]);
        g.set_transform(0, &Mat4::IDENTITY.to_cols_array());
        let g = g.commit();
        let id = top.attach_geometry(&g);
        if self.slots.len() <= id as usize {
            self.slots
                .resize(id as usize + 1, Slot::Ids(Arc::from(Vec::new())));
        }
        self.slots[id as usize] = slot;
        Ok(id)
    }

    /// The flat hit of primitive `prim` of instance `inst`.
    fn hit_of(&self, frame: &Frame, t: f32, inst: u32, prim: u32, u: f32, v: f32) -> Option<Hit> {
        if inst == INVALID_ID {
            return None;
        }
        let (tri, mesh) = match self.slots.get(inst as usize)? {
            Slot::Ids(ids) => {
                let tri = *ids.get(prim as usize)?;
                (tri, frame.mesh_of(tri))
            }
            Slot::Rigid { mesh, first_tri } => (first_tri + prim, *mesh),
        };
        ((tri as usize) < frame.len()).then_some(Hit { t, tri, mesh, u, v })
    }
}

impl Accel for EmbreeInstanced {
    type Scratch = Counters;

    fn name(&self) -> String {
        "embree-inst-16".into()
    }

    fn update(&mut self, frame: &Frame) -> Result<UpdateStats> {
        let (Some(top), Some(anim)) = (self.top.as_mut(), self.anim.as_ref()) else {
            return Err(Error::arg(
                "accel",
                "embree-inst-16 is built from the scene's motion classes: use \
                 EmbreeInstanced::build(scene) (AccelKind::visit)",
            ));
        };
        if frame.len() != self.triangles {
            return Err(Error::arg(
                "frame",
                "not the frame of the scene this was built for",
            ));
        }
        if let Some((c, runs)) = &self.deforming {
            let child = &mut self.children[*c];
            child
                .with_geometry_buffer_mut::<[f32; 3], _>(0, BufferUsage::VERTEX, 0, |vb| {
                    for r in runs {
                        for (d, p) in vb[r.clone()].iter_mut().zip(&frame.positions()[r.clone()]) {
                            *d = p.to_array();
                        }
                    }
                })
                .map_err(|e| err("mapping the vertex buffer", e))?;
            child.update_geometry_buffer(0, BufferUsage::VERTEX, 0);
            child.commit_geometry(0);
            child.commit();
        }
        if !self.rigid.is_empty() && anim.mesh_transforms(frame.time(), &mut self.mats) {
            for &(id, m) in &self.rigid {
                top.set_geometry_transform(id, 0, &self.mats[m].to_cols_array());
                top.commit_geometry(id);
            }
        }
        top.commit();
        Ok(UpdateStats {
            memory_bytes: 0,
            nodes: 0,
            refs: frame.len(),
        })
    }

    fn intersect(&self, frame: &Frame, ray: &Ray, s: &mut Counters) -> Option<Hit> {
        let top = self.top.as_ref()?;
        if !ray.is_valid() || ray.t_min > ray.t_max {
            return None;
        }
        crate::count!(s, rays += 1);
        let mut ctx = IntersectContext::coherent();
        let mut rh = super::embree::ray_hit(ray);
        top.intersect(&mut ctx, &mut rh);
        let h = &rh.hit;
        (h.geomID != INVALID_ID)
            .then(|| self.hit_of(frame, rh.ray.tfar, h.instID[0], h.primID, h.u, h.v))
            .flatten()
    }

    fn trace_tile(
        &self,
        frame: &Frame,
        tile: &TileRays,
        out: &mut [Option<Hit>],
        s: &mut Counters,
    ) {
        let Some(top) = self.top.as_ref() else {
            out.fill(None);
            return;
        };
        let (w, h) = (tile.width as usize, tile.height() as usize);
        let mut ctx = IntersectContext::coherent();
        for by in (0..h).step_by(4) {
            for bx in (0..w).step_by(4) {
                let mut lanes = [usize::MAX; 16];
                let mut valid = [ValidMask::Invalid; 16];
                let mut rays = Ray16::empty();
                for (lane, slot) in lanes.iter_mut().enumerate() {
                    let (x, y) = (bx + lane % 4, by + lane / 4);
                    let p = y * w + x;
                    if x >= w || y >= h || !tile.ray(p).is_valid() {
                        if x < w && y < h {
                            out[p] = None;
                        }
                        continue;
                    }
                    let r = tile.ray(p);
                    *slot = p;
                    valid[lane] = ValidMask::Valid;
                    let (o, d) = (r.origin.to_array(), r.dir.to_array());
                    rays.org_x[lane] = o[0];
                    rays.org_y[lane] = o[1];
                    rays.org_z[lane] = o[2];
                    rays.dir_x[lane] = d[0];
                    rays.dir_y[lane] = d[1];
                    rays.dir_z[lane] = d[2];
                    rays.tnear[lane] = r.t_min;
                    rays.tfar[lane] = r.t_max;
                }
                crate::count!(
                    s,
                    rays += lanes.iter().filter(|&&p| p != usize::MAX).count()
                );
                let mut rh = RayHit16 {
                    ray: rays,
                    hit: Hit16::new(),
                };
                top.intersect16(&mut ctx, &mut rh, &ValidMaskN::new(valid));
                for (lane, &p) in lanes.iter().enumerate().filter(|(_, &p)| p != usize::MAX) {
                    let hit = &rh.hit;
                    out[p] = (hit.geomID[lane] != INVALID_ID)
                        .then(|| {
                            self.hit_of(
                                frame,
                                rh.ray.tfar[lane],
                                hit.instID[0][lane],
                                hit.primID[lane],
                                hit.u[lane],
                                hit.v[lane],
                            )
                        })
                        .flatten();
                }
            }
        }
        for p in (w * h).min(out.len())..out.len() {
            out[p] = self.intersect(frame, &tile.ray(p), s);
        }
    }
}
