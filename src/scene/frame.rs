use super::hit_filter::HitFilter;
use crate::error::{Error, Result};
use crate::math::Aabb;
use glam::Vec3A;
use std::sync::Arc;

/// Where a mesh's triangles start in the frame's triangle array.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MeshRange {
    /// Index of the mesh's first triangle.
    pub first_tri: u32,
    /// Mesh index in the scene.
    pub mesh: u32,
}

/// World-space geometry of one instant; owned by the caller and reused frame to frame. Every
/// structure reads vertices from here at trace time, so one buffer serves them all.
///
/// **Invariants** (checked by [`Frame::new`], kept by every mutation): every triangle index is
/// below `positions().len()`, and the mesh ranges start at triangle 0 (when there is a triangle)
/// with first triangles in order and at most `len()`. Positions may be non-finite: a triangle
/// with a non-finite vertex is never hit and is left out of every box. The time is any `f32`;
/// the structures built from the whole animation refuse a non-finite one.
#[derive(Clone, Debug)]
pub struct Frame {
    time: f32,
    positions: Vec<Vec3A>,
    triangles: Arc<[[u32; 3]]>,
    mesh_of: Arc<[MeshRange]>,
    /// Which candidate hits are part of the surface (single-sided and masked materials);
    /// `None` when every hit is.
    pub(crate) hit_filter: Option<Arc<HitFilter>>,
}

impl Frame {
    /// A frame at `time` from vertex `positions`, `triangles` (indices into `positions`) and the
    /// meshes' triangle ranges `mesh_of` (by first triangle); an error unless the invariants of
    /// [`Frame`] hold.
    pub fn new(
        time: f32,
        positions: Vec<Vec3A>,
        triangles: Arc<[[u32; 3]]>,
        mesh_of: Arc<[MeshRange]>,
    ) -> Result<Self> {
        check_indices(&triangles, positions.len())?;
        check_mesh_ranges(&mesh_of, triangles.len())?;
        Ok(Self {
            time,
            positions,
            triangles,
            mesh_of,
            hit_filter: None,
        })
    }

    /// A frame at time 0 from explicit geometry with one mesh (for tests and simple uses);
    /// checked like [`Frame::new`].
    pub fn from_triangles(positions: Vec<Vec3A>, triangles: Vec<[u32; 3]>) -> Result<Self> {
        let mesh_of = vec![MeshRange {
            first_tri: 0,
            mesh: 0,
        }];
        Self::new(0.0, positions, triangles.into(), mesh_of.into())
    }

    /// The time the frame was evaluated at.
    #[inline]
    pub fn time(&self) -> f32 {
        self.time
    }

    /// World-space vertex positions.
    #[inline]
    pub fn positions(&self) -> &[Vec3A] {
        &self.positions
    }

    /// Triangles as indices into [`Frame::positions`], shared by every frame of a scene.
    #[inline]
    pub fn triangles(&self) -> &Arc<[[u32; 3]]> {
        &self.triangles
    }

    /// Triangle ranges of the meshes, by first triangle.
    #[inline]
    pub fn mesh_ranges(&self) -> &Arc<[MeshRange]> {
        &self.mesh_of
    }

    /// The positions to overwrite in place (an animation evaluating into the frame): their
    /// number is fixed, so every triangle index stays valid.
    #[inline]
    pub fn positions_mut(&mut self) -> &mut [Vec3A] {
        &mut self.positions
    }

    /// Sets the time the positions belong to.
    #[inline]
    pub fn set_time(&mut self, time: f32) {
        self.time = time;
    }

    /// Overwrites every position with those of `src` and sets the time; an error (the frame
    /// unchanged in length) unless `src` yields exactly `positions().len()` positions.
    pub fn refill(&mut self, time: f32, src: impl IntoIterator<Item = Vec3A>) -> Result<()> {
        let mut src = src.into_iter();
        let mut n = 0;
        for (d, p) in self.positions.iter_mut().zip(&mut src) {
            *d = p;
            n += 1;
        }
        let extra = if n == self.positions.len() {
            src.count()
        } else {
            0
        };
        if n != self.positions.len() || extra > 0 {
            return Err(Error::InvalidScene(format!(
                "a refill of a frame of {} vertices gave {}",
                self.positions.len(),
                n + extra
            )));
        }
        self.time = time;
        Ok(())
    }

    /// A frame without vertices or triangles (a buffer to fill).
    pub(crate) fn empty() -> Self {
        Self {
            time: f32::NAN,
            positions: Vec::new(),
            triangles: Arc::new([]),
            mesh_of: Arc::new([]),
            hit_filter: None,
        }
    }

    /// Makes this the frame of a scene with `triangles`, `mesh_of` (both already checked against
    /// `vertices`) and `vertices` positions, then evaluates it at `time` with `eval`, reusing the
    /// buffer.
    pub(crate) fn reset_and_fill(
        &mut self,
        time: f32,
        triangles: &Arc<[[u32; 3]]>,
        mesh_of: &Arc<[MeshRange]>,
        vertices: usize,
        eval: impl FnOnce(&mut [Vec3A]),
    ) {
        if !Arc::ptr_eq(&self.triangles, triangles) {
            self.triangles = triangles.clone();
        }
        if !Arc::ptr_eq(&self.mesh_of, mesh_of) {
            self.mesh_of = mesh_of.clone();
        }
        self.positions.resize(vertices, Vec3A::ZERO);
        eval(&mut self.positions);
        self.time = time;
    }

    /// The side and alpha filter of the frame's triangles (`None`: every candidate hit counts).
    #[inline]
    pub(crate) fn hit_filter(&self) -> Option<&HitFilter> {
        self.hit_filter.as_deref()
    }

    /// The three vertices of triangle `i`.
    #[inline]
    pub fn tri(&self, i: u32) -> [Vec3A; 3] {
        let t = self.triangles[i as usize];
        [
            self.positions[t[0] as usize],
            self.positions[t[1] as usize],
            self.positions[t[2] as usize],
        ]
    }

    /// Number of triangles.
    #[inline]
    pub fn len(&self) -> usize {
        self.triangles.len()
    }

    /// True when the frame holds no triangle.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty()
    }

    /// The mesh of triangle `tri` and the triangle ids `lo..hi` that mesh holds (binary search
    /// over mesh starts), for callers that look up many nearby triangles.
    pub fn mesh_span(&self, tri: u32) -> (u32, std::ops::Range<u32>) {
        let m = &self.mesh_of;
        let i = self.mesh_index(tri);
        let lo = m.get(i).map_or(0, |r| r.first_tri);
        let hi = m.get(i + 1).map_or(u32::MAX, |r| r.first_tri);
        (m.get(i).map_or(0, |r| r.mesh), lo..hi)
    }

    /// The mesh that triangle `tri` belongs to (binary search over mesh starts).
    #[inline]
    pub fn mesh_of(&self, tri: u32) -> u32 {
        let m = &self.mesh_of;
        if m.len() <= 1 {
            return m.first().map_or(0, |r| r.mesh);
        }
        m[self.mesh_index(tri)].mesh
    }

    /// The entry of `mesh_of` whose range holds triangle `tri` (0 when none starts before it).
    #[inline]
    fn mesh_index(&self, tri: u32) -> usize {
        self.mesh_of
            .partition_point(|r| r.first_tri <= tri)
            .saturating_sub(1)
    }

    /// The box of triangle `i`, or `None` when a vertex is not finite.
    #[inline]
    pub fn tri_bounds(&self, i: u32) -> Option<Aabb> {
        let [a, b, c] = self.tri(i);
        if a.is_finite() && b.is_finite() && c.is_finite() {
            Some(Aabb::new(a.min(b).min(c), a.max(b).max(c)))
        } else {
            None
        }
    }

    /// Bounds of all finite triangles (vertices of triangles with a non-finite vertex are left out).
    pub fn bounds(&self) -> Aabb {
        (0..self.len() as u32)
            .filter_map(|i| self.tri_bounds(i))
            .fold(Aabb::EMPTY, Aabb::union)
    }
}

/// Checks that every index of `triangles` is below the vertex count `nv`.
pub(crate) fn check_indices(triangles: &[[u32; 3]], nv: usize) -> Result<()> {
    match triangles
        .iter()
        .enumerate()
        .find(|(_, t)| t.iter().any(|&v| v as usize >= nv))
    {
        Some((i, t)) => Err(Error::InvalidScene(format!(
            "triangle {i} has index {t:?} but there are only {nv} vertices"
        ))),
        None => Ok(()),
    }
}

/// Checks that mesh ranges start at triangle 0 (when there are `tris` > 0 triangles) and that
/// their first triangles are in order and at most `tris`.
pub(crate) fn check_mesh_ranges(mesh_of: &[MeshRange], tris: usize) -> Result<()> {
    let first = mesh_of.first().map(|r| r.first_tri);
    if tris > 0 && first != Some(0) {
        return Err(Error::InvalidScene(format!(
            "the first mesh range starts at {first:?}, not at triangle 0"
        )));
    }
    let mut last = 0;
    for (i, r) in mesh_of.iter().enumerate() {
        if r.first_tri < last || r.first_tri as usize > tris {
            return Err(Error::InvalidScene(format!(
                "mesh range {i} starts at triangle {} (after {last}, of {tris})",
                r.first_tri
            )));
        }
        last = r.first_tri;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `mesh_span` names the mesh `mesh_of` does, and its span holds the triangle and every
    /// other triangle of that mesh, for several meshes, a single one and none.
    #[test]
    fn mesh_span_agrees_with_mesh_of() {
        let starts = [(0, 4), (3, 9), (8, 2), (15, 7)];
        let ranges = starts.map(|(first_tri, mesh)| MeshRange { first_tri, mesh });
        let tris = vec![[0, 0, 0]; 20];
        let f = Frame::new(0.0, vec![Vec3A::ZERO], tris.into(), ranges.to_vec().into()).unwrap();
        for tri in 0..20u32 {
            let (mesh, span) = f.mesh_span(tri);
            assert_eq!(mesh, f.mesh_of(tri), "tri {tri}");
            assert!(span.contains(&tri), "tri {tri}: {span:?}");
            let mut inside = span.clone().take_while(|&t| t < 20);
            assert!(inside.all(|t| f.mesh_of(t) == mesh), "tri {tri}: {span:?}");
        }
        let one = Frame::from_triangles(vec![Vec3A::ZERO], vec![[0, 0, 0]; 3]).unwrap();
        assert_eq!(one.mesh_span(2), (0, 0..u32::MAX));
        let none = Frame::new(0.0, Vec::new(), Vec::new().into(), Vec::new().into()).unwrap();
        assert_eq!(none.mesh_span(1).0, none.mesh_of(1));
    }
}
