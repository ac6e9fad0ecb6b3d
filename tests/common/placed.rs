//! Meshes placed by transforms of one object-space shape: an [`Animation`] with rigid (or
//! static) meshes, for the two-level and culling tests.

use dynray::glam::{Mat4, Vec3A};
use dynray::{Animation, MeshMotion, MotionKind};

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
