//! The professional's baseline: Intel Embree 3 (Wald et al. 2014, "Embree: A Kernel Framework for
//! Efficient CPU Ray Tracing": SAH/Morton BVH4/BVH8 builders, SIMD node tests, packet traversal),
//! through the `embree3` crate's safe wrapper; feature `embree`, linking the system's libembree3.
//!
//! `SceneFlags::DYNAMIC`, with `SceneFlags::ROBUST` for the `embree-robust-*` rows. One dynamic
//! triangle geometry whose vertex buffer is rewritten each frame and the scene
//! recommitted, either rebuilt (`RTC_BUILD_QUALITY_LOW`) or refitted (`RTC_BUILD_QUALITY_REFIT`).
//! Rays go through `rtcIntersect1`, or through `rtcIntersect16` in coherent 4×4 blocks of a tile
//! with a coherent intersect context. Shadow rays (the full shading mode) go through Embree's
//! occlusion queries, `rtcOccluded16` on the same 4×4 blocks (`rtcOccluded1` for the
//! one-ray rows): any hit short of the point shadows it, as an Embree user would trace them.
//!
//! Embree's ray–triangle test is f32 Möller–Trumbore-like and not watertight in our sense, and it
//! breaks ties at equal `t` its own way: its disagreements with the f64 reference are counted by
//! the report and the tests (as edge-ambiguous when the ray grazes an edge), not hidden.

use super::{Accel, Counters, TileRays, UpdateStats};
use crate::error::{Error, Result};
use crate::math::{Hit, Ray};
use crate::scene::Frame;
use embree3::{
    BufferUsage, BuildQuality, Device, Format, GeometryKind, Hit16, IntersectContext, Ray16,
    RayHit, RayHit16, Scene, SceneFlags, ValidMask, ValidMaskN, INVALID_ID,
};

/// Rays of one 16-lane packet: the lanes' ray indices in the tile (`usize::MAX`: inactive).
type Lanes = [usize; 16];

/// How the Embree scene follows the animation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum EmbreeBuild {
    /// `RTC_BUILD_QUALITY_LOW`: a fast rebuild every frame.
    Low,
    /// `RTC_BUILD_QUALITY_REFIT`: the BVH is refitted to the new vertices.
    Refit,
}

/// Which Embree query traces a tile.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum EmbreePacket {
    /// `rtcIntersect1` per ray.
    Single,
    /// `rtcIntersect16` over 4×4 blocks of the tile, coherent context.
    Packet16,
}

/// Embree 3 behind the [`Accel`] contract.
pub struct EmbreeAccel {
    build: EmbreeBuild,
    packet: EmbreePacket,
    device: Option<Device>,
    scene: Option<Scene<'static>>,
    geom_id: u32,
    /// Vertex and triangle counts and connectivity the scene was made for.
    made_for: (usize, usize, usize),
    /// `RTC_SCENE_FLAG_ROBUST`: Embree's robust traversal and triangle test (slower).
    robust: bool,
}

fn embree_err(what: &str, e: impl std::fmt::Debug) -> Error {
    Error::Unsupported(format!("embree: {what}: {e:?}"))
}

impl EmbreeAccel {
    /// An empty structure; the Embree device is created by the first [`Accel::update`] (which
    /// reports a failure to create it).
    pub fn new(build: EmbreeBuild, packet: EmbreePacket) -> Self {
        Self {
            build,
            packet,
            device: None,
            scene: None,
            geom_id: 0,
            made_for: (0, 0, 0),
            robust: false,
        }
    }

    /// The same structure with `RTC_SCENE_FLAG_ROBUST` set (`robust`) or not (the default).
    pub fn robust(mut self, robust: bool) -> Self {
        self.robust = robust;
        self
    }

    fn quality(&self) -> BuildQuality {
        match self.build {
            EmbreeBuild::Low => BuildQuality::LOW,
            EmbreeBuild::Refit => BuildQuality::REFIT,
        }
    }

    fn make_scene(&mut self, frame: &Frame) -> Result<()> {
        if self.device.is_none() {
            self.device = Some(Device::new().map_err(|e| embree_err("creating the device", e))?);
        }
        let Some(device) = self.device.as_ref() else {
            return Err(embree_err("creating the device", "no device"));
        };
        let mut scene = device
            .create_scene()
            .map_err(|e| embree_err("creating the scene", e))?;
        scene.set_flags(if self.robust {
            SceneFlags::DYNAMIC | SceneFlags::ROBUST
        } else {
            SceneFlags::DYNAMIC
        });
        scene.set_build_quality(BuildQuality::LOW);
        let mut g = device
            .create_geometry(GeometryKind::TRIANGLE)
            .map_err(|e| embree_err("creating the geometry", e))?;
        g.set_build_quality(self.quality());
        {
            let mut vb = g
                .set_new_buffer::<[f32; 3]>(
                    BufferUsage::VERTEX,
                    0,
                    Format::FLOAT3,
                    12,
                    frame.positions().len().max(1),
                )
                .map_err(|e| embree_err("vertex buffer", e))?;
            for (d, p) in vb.iter_mut().zip(frame.positions()) {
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
                    frame.triangles().len().max(1),
                )
                .map_err(|e| embree_err("index buffer", e))?;
            for (d, t) in ib.iter_mut().zip(frame.triangles().iter()) {
                *d = *t;
            }
        }
        let g = g.commit();
        self.geom_id = scene.attach_geometry(&g);
        scene.commit();
        self.scene = Some(scene);
        Ok(())
    }

    fn hit_of(frame: &Frame, t: f32, prim: u32, geom: u32, u: f32, v: f32) -> Option<Hit> {
        (geom != INVALID_ID && (prim as usize) < frame.len()).then(|| Hit {
            t,
            tri: prim,
            mesh: frame.mesh_of(prim),
            u,
            v,
        })
    }
}

impl Accel for EmbreeAccel {
    type Scratch = Counters;

    fn name(&self) -> String {
        let b = match self.build {
            EmbreeBuild::Low => "low",
            EmbreeBuild::Refit => "refit",
        };
        let p = match self.packet {
            EmbreePacket::Single => 1,
            EmbreePacket::Packet16 => 16,
        };
        let r = if self.robust { "robust-" } else { "" };
        format!("embree-{r}{b}-{p}")
    }

    fn update(&mut self, frame: &Frame) -> Result<UpdateStats> {
        let key = (
            frame.positions().len(),
            frame.len(),
            frame.triangles().as_ptr() as usize,
        );
        if frame.is_empty() {
            self.scene = None;
            self.made_for = key;
            return Ok(UpdateStats::default());
        }
        match self.scene.as_mut() {
            Some(scene) if self.made_for == key => {
                let id = self.geom_id;
                scene
                    .with_geometry_buffer_mut::<[f32; 3], _>(id, BufferUsage::VERTEX, 0, |vb| {
                        for (d, p) in vb.iter_mut().zip(frame.positions()) {
                            *d = p.to_array();
                        }
                    })
                    .map_err(|e| embree_err("mapping the vertex buffer", e))?;
                scene.update_geometry_buffer(id, BufferUsage::VERTEX, 0);
                scene.commit_geometry(id);
                scene.commit();
            }
            _ => {
                self.make_scene(frame)?;
                self.made_for = key;
            }
        }
        Ok(UpdateStats {
            memory_bytes: 0,
            nodes: 0,
            refs: frame.len(),
        })
    }

    fn intersect(&self, frame: &Frame, ray: &Ray, s: &mut Counters) -> Option<Hit> {
        let scene = self.scene.as_ref()?;
        if !ray.is_valid() || ray.t_min > ray.t_max {
            return None;
        }
        crate::count!(s, rays += 1);
        let mut ctx = IntersectContext::coherent();
        let mut rh = ray_hit(ray);
        scene.intersect(&mut ctx, &mut rh);
        Self::hit_of(
            frame,
            rh.ray.tfar,
            rh.hit.primID,
            rh.hit.geomID,
            rh.hit.u,
            rh.hit.v,
        )
    }

    fn trace_tile(
        &self,
        frame: &Frame,
        tile: &TileRays,
        out: &mut [Option<Hit>],
        s: &mut Counters,
    ) {
        if self.packet == EmbreePacket::Single {
            for (i, o) in out.iter_mut().enumerate() {
                *o = self.intersect(frame, &tile.ray(i), s);
            }
            return;
        }
        let Some(scene) = self.scene.as_ref() else {
            out.fill(None);
            return;
        };
        out.fill(None);
        let mut ctx = IntersectContext::coherent();
        let full = for_blocks(tile, |rays, valid, idx| {
            crate::count!(s, rays += idx.iter().filter(|&&i| i != usize::MAX).count());
            let mut rh = RayHit16 {
                ray: rays,
                hit: Hit16::new(),
            };
            scene.intersect16(&mut ctx, &mut rh, valid);
            for (lane, &p) in idx.iter().enumerate() {
                if p != usize::MAX {
                    out[p] = Self::hit_of(
                        frame,
                        rh.ray.tfar[lane],
                        rh.hit.primID[lane],
                        rh.hit.geomID[lane],
                        rh.hit.u[lane],
                        rh.hit.v[lane],
                    );
                }
            }
        });
        // Rays past the last full row, and invalid ones, go one by one.
        for (p, o) in out.iter_mut().enumerate().skip(full) {
            *o = self.intersect(frame, &tile.ray(p), s);
        }
    }

    fn occlusion_shadows(&self) -> bool {
        true
    }

    fn occluded(&self, _: &Frame, ray: &Ray, s: &mut Counters) -> bool {
        let Some(scene) = self.scene.as_ref() else {
            return false;
        };
        if !ray.is_valid() || ray.t_min > ray.t_max {
            return false;
        }
        crate::count!(s, rays += 1);
        let mut ctx = IntersectContext::coherent();
        let mut r = embree3::Ray::segment(
            ray.origin.to_array(),
            ray.dir.to_array(),
            ray.t_min,
            ray.t_max,
        );
        scene.occluded(&mut ctx, &mut r)
    }

    fn occluded_tile(&self, frame: &Frame, tile: &TileRays, out: &mut [bool], s: &mut Counters) {
        let Some(scene) = self
            .scene
            .as_ref()
            .filter(|_| self.packet == EmbreePacket::Packet16)
        else {
            for (i, o) in out.iter_mut().enumerate() {
                *o = self.occluded(frame, &tile.ray(i), s);
            }
            return;
        };
        out.fill(false);
        let mut ctx = IntersectContext::coherent();
        let full = for_blocks(tile, |mut rays, valid, idx| {
            crate::count!(s, rays += idx.iter().filter(|&&i| i != usize::MAX).count());
            scene.occluded16(&mut ctx, &mut rays, valid);
            for (lane, &p) in idx.iter().enumerate() {
                if p != usize::MAX {
                    out[p] = rays.tfar[lane] == f32::NEG_INFINITY;
                }
            }
        });
        for (p, o) in out.iter_mut().enumerate().skip(full) {
            *o = self.occluded(frame, &tile.ray(p), s);
        }
    }
}

/// Calls `f` with every 4×4 block of the tile's full rows as an Embree 16-ray packet, its
/// valid mask and its lanes' ray indices; returns the number of rays in full rows (the caller
/// traces the rest one by one). Invalid rays (`Ray::is_valid`) are left out of the packets: the
/// caller's per-ray query answers them.
fn for_blocks(tile: &TileRays, mut f: impl FnMut(Ray16, &ValidMaskN<16>, &Lanes)) -> usize {
    let w = tile.width as usize;
    let h = tile.height() as usize;
    let mut idx: Lanes = [usize::MAX; 16];
    for by in (0..h).step_by(4) {
        for bx in (0..w).step_by(4) {
            let mut valid = [ValidMask::Invalid; 16];
            let mut rays = Ray16::empty();
            for (lane, i) in idx.iter_mut().enumerate() {
                let (x, y) = (bx + lane % 4, by + lane / 4);
                *i = usize::MAX;
                if x >= w || y >= h {
                    continue;
                }
                let p = y * w + x;
                let r = tile.ray(p);
                if !r.is_valid() {
                    continue;
                }
                *i = p;
                valid[lane] = ValidMask::Valid;
                rays.org_x[lane] = r.origin.x;
                rays.org_y[lane] = r.origin.y;
                rays.org_z[lane] = r.origin.z;
                rays.dir_x[lane] = r.dir.x;
                rays.dir_y[lane] = r.dir.y;
                rays.dir_z[lane] = r.dir.z;
                rays.tnear[lane] = r.t_min;
                rays.tfar[lane] = r.t_max;
            }
            f(rays, &ValidMaskN::new(valid), &idx);
        }
    }
    w * h
}

/// Embree's ray-hit record for `ray` over its range (single-ray queries of every Embree row).
pub(super) fn ray_hit(ray: &Ray) -> RayHit {
    RayHit::from_ray(embree3::Ray::segment(
        ray.origin.to_array(),
        ray.dir.to_array(),
        ray.t_min,
        ray.t_max,
    ))
}
