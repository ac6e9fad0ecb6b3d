use glam::{Mat4, Vec3A};

/// How a scene, or one mesh of it, moves, as reported by `dynray info` and used by
/// `--accel auto` to pick a structure per part.
///
/// A whole scene reports one of the first four ([`Animation::motion`]). Per mesh
/// ([`Animation::mesh_motion`]) a glTF loader says `Static` (no animated node above it, no skin,
/// no animated morph weights), `Rigid` (node animation only: one affine transform per frame),
/// `Skinned` or `Morph`; per-vertex animations (OBJ sequences, procedural scenes) report the
/// scene's kind for every mesh.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum MotionKind {
    /// Nothing moves.
    Static,
    /// Whole meshes move rigidly (node animation).
    Rigid,
    /// Smooth deformation (skinning, morph targets, procedural deformers).
    Deforming,
    /// Arbitrary per-vertex motion with no coherence (simulation output, explosions).
    Incoherent,
    /// A skinned mesh (per mesh only): vertices blend joint transforms.
    Skinned,
    /// A mesh with animated morph target weights (per mesh only; skinned and morphed meshes
    /// report `Skinned`).
    Morph,
}

impl MotionKind {
    /// The short name `dynray info` prints (`static`, `rigid`, `deforming`, `incoherent`,
    /// `skinned`, `morph`).
    pub fn name(self) -> &'static str {
        match self {
            MotionKind::Static => "static",
            MotionKind::Rigid => "rigid",
            MotionKind::Deforming => "deforming",
            MotionKind::Incoherent => "incoherent",
            MotionKind::Skinned => "skinned",
            MotionKind::Morph => "morph",
        }
    }

    /// True when the vertices change over time.
    pub fn moves(self) -> bool {
        self != MotionKind::Static
    }
}

/// The motion of one mesh of a scene, as the file says it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct MeshMotion {
    /// How the mesh moves.
    pub kind: MotionKind,
    /// Meshes with equal `shape` draw the same object-space geometry (one glTF mesh primitive
    /// drawn by several nodes, e.g. CesiumMilkTruck's wheels): their object-space vertices
    /// ([`Animation::object_positions`]) are equal, so one bottom-level structure serves them.
    pub shape: u32,
}

/// Vertex positions of a whole scene as a function of time. Implementations write into the
/// caller's buffer and allocate nothing per call, so evaluating a frame is cheap and repeatable.
pub trait Animation: Send + Sync {
    /// Number of vertices written by [`Animation::evaluate`].
    fn vertex_count(&self) -> usize;
    /// Writes the positions at time `t` into `out` (`out.len() == vertex_count()`).
    fn evaluate(&self, t: f32, out: &mut [Vec3A]);
    /// How the scene moves.
    fn motion(&self) -> MotionKind;
    /// Increasing times between which every vertex moves on the straight line between its
    /// positions at the two times (keyframes with linear interpolation, as [`Keyframes`]
    /// evaluates them), and stays put outside them; `None` when that is not known.
    fn linear_keys(&self) -> Option<&[f32]> {
        None
    }
    /// The motion of every mesh of the scene, in mesh order, when the animation knows it per
    /// mesh (glTF); `None` means every mesh moves as [`Animation::motion`] says.
    fn mesh_motion(&self) -> Option<&[MeshMotion]> {
        None
    }
    /// Object-space vertices of mesh `mesh` (the positions before its transform) for meshes
    /// whose motion is `Static` or `Rigid`; `None` otherwise or when unknown.
    fn object_positions(&self, _mesh: usize) -> Option<&[Vec3A]> {
        None
    }
    /// Writes every mesh's object→world transform at `t` into `out` (one per mesh; meaningful
    /// for `Static` and `Rigid` meshes: `evaluate` writes `M · p` for each object-space vertex
    /// `p`) and returns true; false when the animation has no per-mesh transforms.
    fn mesh_transforms(&self, _t: f32, _out: &mut [Mat4]) -> bool {
        false
    }
    /// Which meshes carry shading normals from their file, one flag per scene mesh in mesh
    /// order; `None` (the default) when none does. The renderer computes area-weighted vertex
    /// normals for the meshes not flagged.
    fn normal_meshes(&self) -> Option<&[bool]> {
        None
    }
    /// Writes the unit world-space shading normals at `t` of the vertices of the meshes that
    /// [`Animation::normal_meshes`] flags into `out` (`out.len() == vertex_count()`), moved like
    /// the positions; every other entry is left as it was.
    fn evaluate_normals(&self, _t: f32, _out: &mut [Vec3A]) {}
    /// For every vertex, the vertex whose computed (area-weighted) normal it shares: a loader
    /// that splits a vertex for its texture coordinates gives the copies their original, so the
    /// computed normals stay smooth across the seam. `None` (the default): each its own.
    fn normal_weld(&self) -> Option<&[u32]> {
        None
    }
}

/// Positions that never change.
#[derive(Clone, Debug)]
pub struct StaticPositions(pub Vec<Vec3A>);

impl Animation for StaticPositions {
    fn vertex_count(&self) -> usize {
        self.0.len()
    }
    fn evaluate(&self, _t: f32, out: &mut [Vec3A]) {
        out.copy_from_slice(&self.0);
    }
    fn motion(&self) -> MotionKind {
        MotionKind::Static
    }
}

/// Keyframed positions with linear interpolation between keys; clamped before the first and
/// after the last key. Every key holds all vertices (constant connectivity).
#[derive(Clone, Debug)]
pub struct Keyframes {
    times: Vec<f32>,
    keys: Vec<Vec<Vec3A>>,
    motion: MotionKind,
}

impl Keyframes {
    /// Keys at strictly increasing `times`, each with the same vertex count.
    pub fn new(times: Vec<f32>, keys: Vec<Vec<Vec3A>>, motion: MotionKind) -> crate::Result<Self> {
        use crate::Error;
        if times.is_empty() || times.len() != keys.len() {
            return Err(Error::InvalidScene(format!(
                "{} key times for {} keyframes",
                times.len(),
                keys.len()
            )));
        }
        if let Some(w) = times
            .windows(2)
            .position(|w| w[0].partial_cmp(&w[1]) != Some(std::cmp::Ordering::Less))
        {
            return Err(Error::InvalidScene(format!(
                "key times must increase: key {} at {} follows {}",
                w + 1,
                times[w + 1],
                times[w]
            )));
        }
        let n = keys[0].len();
        if let Some(k) = keys.iter().position(|k| k.len() != n) {
            return Err(Error::InvalidScene(format!(
                "keyframe {k} has {} vertices, keyframe 0 has {n}",
                keys[k].len()
            )));
        }
        Ok(Self {
            times,
            keys,
            motion,
        })
    }

    /// The key times.
    pub fn times(&self) -> &[f32] {
        &self.times
    }

    /// Writes the values of vertices `range` at time `t` into `out` (`out.len() ==
    /// range.len()`, the range within the keys).
    pub(crate) fn evaluate_range(&self, t: f32, range: std::ops::Range<usize>, out: &mut [Vec3A]) {
        let n = self.times.len();
        let key = |k: usize| &self.keys[k][range.clone()];
        let i = self.times.partition_point(|&k| k <= t);
        if i == 0 || n == 1 || !t.is_finite() {
            out.copy_from_slice(key(0));
        } else if i >= n {
            out.copy_from_slice(key(n - 1));
        } else {
            let (t0, t1) = (self.times[i - 1], self.times[i]);
            let s = (t - t0) / (t1 - t0);
            for ((o, &p), &q) in out.iter_mut().zip(key(i - 1)).zip(key(i)) {
                *o = p + (q - p) * s;
            }
        }
    }
}

impl Animation for Keyframes {
    fn vertex_count(&self) -> usize {
        self.keys[0].len()
    }
    fn evaluate(&self, t: f32, out: &mut [Vec3A]) {
        self.evaluate_range(t, 0..self.keys[0].len(), out);
    }
    fn motion(&self) -> MotionKind {
        self.motion
    }
    fn linear_keys(&self) -> Option<&[f32]> {
        Some(&self.times)
    }
}
