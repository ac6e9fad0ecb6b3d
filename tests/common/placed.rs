//! Meshes placed by transforms of one object-space shape: an [`Animation`] with rigid (or
//! static) meshes, for the two-level and culling tests.

use dynray::glam::{Mat4, Vec3A};
use dynray::{Animation, Camera, CameraTrack, Mesh, MeshMotion, MotionKind, Scene};
use std::sync::Arc;

/// A mesh's motion class and its transform over time.
pub type Placement = (MotionKind, fn(f32) -> Mat4);

/// Meshes placed by transforms of one object-space shape.
pub struct Placed {
    pub object: Vec<Vec3A>,
    pub meshes: Vec<Placement>,
    pub motion: Vec<MeshMotion>,
}

impl Animation for Placed {
    fn vertex_count(&self) -> usize {
        self.object.len() * self.meshes.len()
    }
    fn evaluate(&self, t: f32, out: &mut [Vec3A]) {
        let n = self.object.len();
        for (m, (_, f)) in self.meshes.iter().enumerate() {
            let mat = f(t);
            for (o, &p) in out[m * n..(m + 1) * n].iter_mut().zip(&self.object) {
                *o = mat.transform_point3a(p);
            }
        }
    }
    fn motion(&self) -> MotionKind {
        MotionKind::Rigid
    }
    fn mesh_motion(&self) -> Option<&[MeshMotion]> {
        Some(&self.motion)
    }
    fn object_positions(&self, _mesh: usize) -> Option<&[Vec3A]> {
        Some(&self.object)
    }
    fn mesh_transforms(&self, t: f32, out: &mut [Mat4]) -> bool {
        for (o, (_, f)) in out.iter_mut().zip(&self.meshes) {
            *o = f(t);
        }
        true
    }
}

impl Placed {
    /// A scene `name` of one mesh per placement, each drawing the shape `object` with
    /// triangles `quads`, over times 0..1 at 10 fps, seen from (0, 0, 4).
    pub fn scene(
        name: &str,
        object: Vec<Vec3A>,
        quads: &[[u32; 3]],
        meshes: Vec<Placement>,
    ) -> Scene {
        let (nv, nt) = (object.len() as u32, quads.len() as u32);
        let mut tris = Vec::new();
        let mut scene_meshes = Vec::new();
        for m in 0..meshes.len() as u32 {
            tris.extend(quads.iter().map(|q| q.map(|v| v + m * nv)));
            scene_meshes.push(Mesh {
                name: format!("m{m}"),
                color: [0.5; 3],
                tris: m * nt..(m + 1) * nt,
                verts: m * nv..(m + 1) * nv,
            });
        }
        let motion = meshes
            .iter()
            .map(|&(kind, _)| MeshMotion { kind, shape: 0 })
            .collect();
        let anim = Arc::new(Placed {
            object,
            meshes,
            motion,
        });
        let cam = Camera {
            eye: Vec3A::new(0.0, 0.0, 4.0),
            target: Vec3A::ZERO,
            up: Vec3A::Y,
            vfov_deg: 50.0,
            ortho: None,
        };
        Scene::new(
            name,
            scene_meshes,
            tris,
            anim,
            CameraTrack::Fixed(cam),
            (0.0, 1.0),
            10.0,
        )
        .expect("a valid placed scene")
    }
}
