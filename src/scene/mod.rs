//! Scenes: meshes with constant connectivity, an [`Animation`] that evaluates every vertex
//! position at a time `t`, a [`Camera`] (optionally animated), and the [`Frame`] a structure is
//! built from.

mod animation;
mod camera;
mod fit;
mod frame;
pub(crate) mod hit_filter;
mod lights;
mod material;
pub(crate) mod normals;
pub mod procedural;

pub use animation::{Animation, Keyframes, MeshMotion, MotionKind, StaticPositions};
pub use camera::{Camera, CameraBasis, CameraTrack};
pub use fit::{fit_camera, Fit, FIT_MARGIN};
pub use frame::{Frame, MeshRange};
pub use lights::{PunctualKind, PunctualLight, PunctualSource};
pub use material::{
    linear_to_srgb, srgb_to_linear, AlphaMode, Appearance, Filter, Image, Material, Texture,
    TextureRef, Wrap,
};

use crate::error::{Error, Result};
use crate::math::Aabb;
use glam::Vec3A;
use std::sync::Arc;

/// One mesh of a scene: a name, a colour for shading, and its slice of the scene's triangles
/// and vertices.
#[derive(Clone, Debug, PartialEq)]
pub struct Mesh {
    /// Name (from the file, or generated).
    pub name: String,
    /// Base colour, linear RGB.
    pub color: [f32; 3],
    /// Triangles `tris.start..tris.end` of the scene belong to this mesh.
    pub tris: std::ops::Range<u32>,
    /// Vertices `verts.start..verts.end` of the scene belong to this mesh.
    pub verts: std::ops::Range<u32>,
}

/// An animated scene: constant connectivity, positions from an [`Animation`].
#[derive(Clone)]
///
/// The fields are private: [`Scene::new`] checks the invariants once (indices, mesh ranges, time
/// range, frame rate) and the setters keep them, so every structure can trust a scene's frames.
pub struct Scene {
    name: String,
    meshes: Vec<Mesh>,
    triangles: Arc<[[u32; 3]]>,
    mesh_of: Arc<[MeshRange]>,
    animation: Arc<dyn Animation>,
    camera: CameraTrack,
    time_range: (f32, f32),
    fps: f32,
    appearance: Arc<Appearance>,
    lights: Arc<[PunctualLight]>,
}

impl std::fmt::Debug for Scene {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Scene")
            .field("name", &self.name)
            .field("meshes", &self.meshes.len())
            .field("triangles", &self.triangles.len())
            .field("vertices", &self.animation.vertex_count())
            .field("time_range", &self.time_range)
            .field("fps", &self.fps)
            .finish()
    }
}

impl Scene {
    /// A static scene of one mesh from explicit geometry (tests, simple uses, fuzzing): checked
    /// like [`Scene::new`] (every index below `positions.len()`), and every position must be
    /// finite. The camera looks down `-z` at the geometry's bounds.
    pub fn from_triangles(positions: Vec<Vec3A>, triangles: Vec<[u32; 3]>) -> Result<Self> {
        if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
            return Err(Error::InvalidScene(format!(
                "vertex {i} is not finite: {:?}",
                positions[i]
            )));
        }
        let b = Aabb::from_points(positions.iter().copied());
        let (center, radius) = if b.is_valid() {
            (b.center(), (0.5 * b.extent().length()).max(1e-3))
        } else {
            (Vec3A::ZERO, 1.0)
        };
        let camera = CameraTrack::Fixed(Camera {
            eye: center + Vec3A::new(0.0, 0.0, 3.0 * radius),
            target: center,
            up: Vec3A::Y,
            vfov_deg: 45.0,
            ortho: None,
        });
        let mesh = Mesh {
            name: "triangles".into(),
            color: [0.8, 0.8, 0.8],
            tris: 0..triangles.len() as u32,
            verts: 0..positions.len() as u32,
        };
        let animation = Arc::new(StaticPositions(positions));
        Self::new(
            "triangles",
            vec![mesh],
            triangles,
            animation,
            camera,
            (0.0, 0.0),
            30.0,
        )
    }

    /// Assembles a scene and checks its invariants: every index is below the animation's vertex
    /// count, mesh ranges tile the triangle and vertex arrays, the time range is finite and
    /// ordered, and the frame rate is positive.
    pub fn new(
        name: impl Into<String>,
        meshes: Vec<Mesh>,
        triangles: Vec<[u32; 3]>,
        animation: Arc<dyn Animation>,
        camera: CameraTrack,
        time_range: (f32, f32),
        fps: f32,
    ) -> Result<Self> {
        frame::check_indices(&triangles, animation.vertex_count())?;
        if !(time_range.0.is_finite() && time_range.1.is_finite() && time_range.0 <= time_range.1) {
            return Err(Error::InvalidScene(format!(
                "time range {time_range:?} is not finite and ordered"
            )));
        }
        if !(fps.is_finite() && fps > 0.0) {
            return Err(Error::InvalidScene(format!(
                "frame rate {fps} is not positive"
            )));
        }
        let mut next = 0u32;
        let mut mesh_of = Vec::with_capacity(meshes.len());
        for (m, mesh) in meshes.iter().enumerate() {
            if mesh.tris.start != next || mesh.tris.end < mesh.tris.start {
                return Err(Error::InvalidScene(format!(
                    "mesh {m} ({}) covers triangles {:?}, expected to start at {next}",
                    mesh.name, mesh.tris
                )));
            }
            next = mesh.tris.end;
            mesh_of.push(MeshRange {
                first_tri: mesh.tris.start,
                mesh: m as u32,
            });
        }
        if next as usize != triangles.len() {
            return Err(Error::InvalidScene(format!(
                "meshes cover {next} triangles, the scene has {}",
                triangles.len()
            )));
        }
        Ok(Self {
            name: name.into(),
            meshes,
            triangles: triangles.into(),
            mesh_of: mesh_of.into(),
            animation,
            camera,
            time_range,
            fps,
            appearance: Arc::default(),
            lights: Arc::new([]),
        })
    }

    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// Time of frame number `f` (`time_range.0 + f / fps`).
    pub fn frame_time(&self, f: u32) -> f32 {
        self.time_range.0 + f as f32 / self.fps
    }

    /// Number of frames in the time range (at least 1).
    pub fn frame_count(&self) -> u32 {
        (((self.time_range.1 - self.time_range.0) * self.fps).floor() as u32) + 1
    }

    /// A new frame buffer for this scene (positions at `time_range.0`).
    pub fn frame(&self) -> Frame {
        let mut f = Frame::empty();
        self.evaluate(self.time_range.0, &mut f);
        f
    }

    /// Evaluates the animation at `t` into `frame`, reusing its buffer. A frame of another scene
    /// becomes this scene's (its triangles and vertex count replaced).
    pub fn evaluate(&self, t: f32, frame: &mut Frame) {
        let n = self.animation.vertex_count();
        let foreign = !Arc::ptr_eq(frame.triangles(), &self.triangles);
        frame.reset_and_fill(t, &self.triangles, &self.mesh_of, n, |p| {
            self.animation.evaluate(t, p)
        });
        if foreign {
            frame.hit_filter = hit_filter::HitFilter::of_scene(self);
        }
    }

    /// Name (from the file, or the procedural scene's).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Meshes, in triangle order.
    pub fn meshes(&self) -> &[Mesh] {
        &self.meshes
    }

    /// Scene-wide vertex indices (`[u32; 3]` per triangle), constant over the animation.
    pub fn triangles(&self) -> &Arc<[[u32; 3]]> {
        &self.triangles
    }

    /// Triangle ranges of the meshes, by first triangle (derived from the meshes).
    pub fn mesh_ranges(&self) -> &Arc<[MeshRange]> {
        &self.mesh_of
    }

    /// Evaluates every vertex at a time.
    pub fn animation(&self) -> &Arc<dyn Animation> {
        &self.animation
    }

    /// The camera over time.
    pub fn camera(&self) -> &CameraTrack {
        &self.camera
    }

    /// Time range of the animation in seconds.
    pub fn time_range(&self) -> (f32, f32) {
        self.time_range
    }

    /// Frames per second used to turn frame numbers into times.
    pub fn fps(&self) -> f32 {
        self.fps
    }

    /// Materials, textures and per-vertex attributes (empty: each mesh's colour).
    pub fn appearance(&self) -> &Arc<Appearance> {
        &self.appearance
    }

    /// The file's lights (empty: the renderer's key light).
    pub fn lights(&self) -> &Arc<[PunctualLight]> {
        &self.lights
    }

    /// Replaces the camera (a framing, a file camera, the user's).
    pub fn set_camera(&mut self, camera: CameraTrack) {
        self.camera = camera;
    }

    /// Replaces the lights.
    pub fn set_lights(&mut self, lights: impl Into<Arc<[PunctualLight]>>) {
        self.lights = lights.into();
    }

    /// Replaces the appearance; an error unless it names a material (if any) for at most every
    /// mesh, each below the material count, and its per-vertex attributes are empty or one per
    /// vertex.
    pub fn set_appearance(&mut self, app: impl Into<Arc<Appearance>>) -> Result<()> {
        let app = app.into();
        let nv = self.animation.vertex_count();
        let nm = app.materials.len();
        if app.mesh_material.len() > self.meshes.len() {
            return Err(Error::InvalidScene(format!(
                "materials are named for {} meshes, the scene has {}",
                app.mesh_material.len(),
                self.meshes.len()
            )));
        }
        if let Some(m) = app
            .mesh_material
            .iter()
            .flatten()
            .find(|&&m| m as usize >= nm)
        {
            return Err(Error::InvalidScene(format!(
                "material {m} is named but there are {nm}"
            )));
        }
        for (what, n) in [("uv", app.uv.len()), ("colour", app.color.len())] {
            if n != 0 && n != nv {
                return Err(Error::InvalidScene(format!(
                    "{n} vertex {what}s for {nv} vertices"
                )));
            }
        }
        self.appearance = app;
        Ok(())
    }

    /// The same scene with another `animation` of as many vertices and another `name` (a
    /// resampled or edited motion).
    pub fn with_animation(
        &self,
        name: impl Into<String>,
        animation: Arc<dyn Animation>,
    ) -> Result<Self> {
        let (old, new) = (self.animation.vertex_count(), animation.vertex_count());
        if old != new {
            return Err(Error::InvalidScene(format!(
                "the new animation has {new} vertices, the scene {old}"
            )));
        }
        Ok(Self {
            name: name.into(),
            animation,
            ..self.clone()
        })
    }

    /// The motion of mesh `m`: the animation's per-mesh motion when it has one, else the scene's
    /// kind (every mesh its own shape).
    pub fn mesh_motion(&self, m: usize) -> MeshMotion {
        self.animation
            .mesh_motion()
            .and_then(|v| v.get(m).copied())
            .unwrap_or(MeshMotion {
                kind: self.animation.motion(),
                shape: m as u32,
            })
    }

    /// Meshes and triangles per motion kind, in the order kinds first occur, for reports.
    pub fn motion_counts(&self) -> Vec<(MotionKind, usize, usize)> {
        let mut out: Vec<(MotionKind, usize, usize)> = Vec::new();
        for (m, mesh) in self.meshes.iter().enumerate() {
            let k = self.mesh_motion(m).kind;
            let n = mesh.tris.len();
            match out.iter_mut().find(|e| e.0 == k) {
                Some(e) => {
                    e.1 += 1;
                    e.2 += n;
                }
                None => out.push((k, 1, n)),
            }
        }
        out
    }

    /// The bounds of the animation over `samples` evenly spaced times (vertices that are not
    /// finite are ignored).
    pub fn animation_bounds(&self, samples: u32) -> Aabb {
        let mut f = self.frame();
        let mut b = Aabb::EMPTY;
        let s = samples.max(1);
        for i in 0..s {
            let t = if s == 1 {
                self.time_range.0
            } else {
                self.time_range.0
                    + (self.time_range.1 - self.time_range.0) * i as f32 / (s - 1) as f32
            };
            self.evaluate(t, &mut f);
            b = b.union(f.bounds());
        }
        b
    }
}
