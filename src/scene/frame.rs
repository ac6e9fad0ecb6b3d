use super::hit_filter::HitFilter;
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
#[derive(Clone, Debug)]
pub struct Frame {
    /// The time the frame was evaluated at.
    pub time: f32,
    /// World-space vertex positions.
    pub positions: Vec<Vec3A>,
    /// Triangles as indices into `positions`, shared by every frame of a scene.
    pub triangles: Arc<[[u32; 3]]>,
    /// Triangle ranges of the meshes, by first triangle.
    pub mesh_of: Arc<[MeshRange]>,
    /// Which candidate hits are part of the surface (single-sided and masked materials);
    /// `None` when every hit is.
    pub(crate) hit_filter: Option<Arc<HitFilter>>,
}

impl Frame {
    /// A frame from explicit geometry with one mesh (for tests and simple uses).
    pub fn from_triangles(positions: Vec<Vec3A>, triangles: Vec<[u32; 3]>) -> Self {
        Self {
            time: 0.0,
            positions,
            triangles: triangles.into(),
            mesh_of: vec![MeshRange {
                first_tri: 0,
                mesh: 0,
            }]
            .into(),
            hit_filter: None,
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    /// `mesh_span` names the mesh `mesh_of` does, and its span holds the triangle and every
    /// other triangle of that mesh, for several meshes, a single one and none.
    #[test]
    fn mesh_span_agrees_with_mesh_of() {
        let mut f = Frame::from_triangles(Vec::new(), vec![[0, 0, 0]; 20]);
        let starts = [(0, 4), (3, 9), (8, 2), (15, 7)];
        f.mesh_of = starts
            .map(|(first_tri, mesh)| MeshRange { first_tri, mesh })
            .to_vec()
            .into();
        for tri in 0..20u32 {
            let (mesh, span) = f.mesh_span(tri);
            assert_eq!(mesh, f.mesh_of(tri), "tri {tri}");
            assert!(span.contains(&tri), "tri {tri}: {span:?}");
            let mut inside = span.clone().take_while(|&t| t < 20);
            assert!(inside.all(|t| f.mesh_of(t) == mesh), "tri {tri}: {span:?}");
        }
        let one = Frame::from_triangles(Vec::new(), vec![[0, 0, 0]; 3]);
        assert_eq!(one.mesh_span(2), (0, 0..u32::MAX));
        let mut none = one.clone();
        none.mesh_of = Vec::new().into();
        assert_eq!(none.mesh_span(1).0, none.mesh_of(1));
    }
}
