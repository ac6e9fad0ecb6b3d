//! The shading normals of a renderer's frames, kept between frames: the rule and its formula
//! (the file's normals where the animation carries them, else area-weighted vertex normals,
//! Gouraud 1971 with area weights) are [`shading_normals`]'s (`src/scene/normals.rs`).
//!
//! [`VertexNormals`] recomputes a mesh's area-weighted normals only when its vertices moved
//! (compared bit for bit with those of the last computation), so a static mesh costs one
//! comparison per vertex per frame. Per mesh the sums add the same triangles in the same order
//! as one pass over the whole frame would, so the normals are bit for bit those of that pass.
//! A scene whose animation carries file normals, or welds split vertices back for the computed
//! ones, takes [`shading_normals`]'s whole pass every frame.

use crate::scene::normals::shading_normals;
use crate::scene::{Frame, Mesh, Scene};
use glam::Vec3A;
use std::ops::Range;

/// Vertex normals of a scene's frames, recomputed per mesh when it moves.
#[derive(Default)]
pub(crate) struct VertexNormals {
    normals: Vec<Vec3A>,
    /// Positions at the last computation of each mesh's normals.
    seen: Vec<Vec3A>,
    /// Per mesh, its vertex and triangle ranges: `Some` when every triangle lies in one mesh's
    /// range and indexes only that mesh's vertices (then meshes are independent), else `None`
    /// (every frame recomputes everything).
    parts: Option<Vec<(Range<usize>, Range<usize>)>>,
    /// The triangle buffer and vertex count the parts were derived for; `None` before the first
    /// frame.
    key: Option<(usize, usize)>,
}

impl VertexNormals {
    /// The normals of the last [`VertexNormals::update`], one per vertex.
    pub(crate) fn get(&self) -> &[Vec3A] {
        &self.normals
    }

    /// Brings the normals up to date with `frame` of `scene`; returns how many meshes were
    /// recomputed (all of them, as one, when the meshes are not independent or the scene's
    /// animation carries file normals or a weld).
    pub(crate) fn update(&mut self, scene: &Scene, frame: &Frame) -> usize {
        let anim = scene.animation();
        if anim.normal_meshes().is_some() || anim.normal_weld().is_some() {
            self.key = None;
            shading_normals(scene, frame, &mut self.normals);
            return 1;
        }
        self.update_computed(frame, scene.meshes())
    }

    /// [`VertexNormals::update`] for a scene whose normals are all area-weighted ones.
    fn update_computed(&mut self, frame: &Frame, meshes: &[Mesh]) -> usize {
        let key = (frame.triangles().as_ptr() as usize, frame.positions().len());
        let fresh = self.key != Some(key);
        if fresh {
            self.key = Some(key);
            self.parts = independent_parts(frame, meshes);
            self.normals.clear();
            self.normals.resize(key.1, Vec3A::ZERO);
            self.seen.clear();
            self.seen.resize(key.1, Vec3A::ZERO);
        }
        let pos = frame.positions();
        let Some(parts) = &self.parts else {
            accumulate(frame, 0..frame.len(), 0..pos.len(), &mut self.normals);
            return 1;
        };
        let mut done = 0;
        for (verts, tris) in parts {
            let same = |a: &Vec3A, b: &Vec3A| {
                a.to_array().map(f32::to_bits) == b.to_array().map(f32::to_bits)
            };
            if !fresh
                && pos[verts.clone()]
                    .iter()
                    .zip(&self.seen[verts.clone()])
                    .all(|(a, b)| same(a, b))
            {
                continue;
            }
            accumulate(frame, tris.clone(), verts.clone(), &mut self.normals);
            self.seen[verts.clone()].copy_from_slice(&pos[verts.clone()]);
            done += 1;
        }
        done
    }

    /// Bytes held (by capacity).
    pub(crate) fn memory_bytes(&self) -> usize {
        (self.normals.capacity() + self.seen.capacity()) * std::mem::size_of::<Vec3A>()
    }
}

/// The meshes as independent parts (see [`VertexNormals::parts`]), or `None`.
fn independent_parts(frame: &Frame, meshes: &[Mesh]) -> Option<Vec<(Range<usize>, Range<usize>)>> {
    let (nt, nv) = (frame.len(), frame.positions().len());
    let mut covered = 0usize;
    let mut parts = Vec::with_capacity(meshes.len());
    for m in meshes {
        let (tris, verts) = (
            m.tris.start as usize..m.tris.end as usize,
            m.verts.start as usize..m.verts.end as usize,
        );
        if tris.end > nt || verts.end > nv || tris.start > tris.end || verts.start > verts.end {
            return None;
        }
        let inside = frame.triangles()[tris.clone()]
            .iter()
            .all(|t| t.iter().all(|&i| verts.contains(&(i as usize))));
        if !inside {
            return None;
        }
        covered += tris.len();
        parts.push((verts, tris));
    }
    // Every triangle in exactly one mesh, and no vertex in two: the ranges do not overlap.
    let apart = |mut r: Vec<Range<usize>>| {
        r.retain(|r| !r.is_empty());
        r.sort_by_key(|r| r.start);
        r.windows(2).all(|w| w[0].end <= w[1].start)
    };
    let ok = covered == nt
        && apart(parts.iter().map(|p| p.1.clone()).collect())
        && apart(parts.iter().map(|p| p.0.clone()).collect());
    ok.then_some(parts)
}

/// Sets the normals of vertices `verts` from triangles `tris` of `frame` (which index only
/// those vertices, or, for the whole frame, any).
fn accumulate(frame: &Frame, tris: Range<usize>, verts: Range<usize>, out: &mut [Vec3A]) {
    let pos = frame.positions();
    out[verts.clone()].fill(Vec3A::ZERO);
    for t in &frame.triangles()[tris] {
        let [a, b, c] = t.map(|i| pos[i as usize]);
        let n = (b - a).cross(c - a);
        if n.is_finite() {
            for &i in t {
                out[i as usize] += n;
            }
        }
    }
    for n in &mut out[verts] {
        *n = n.normalize_or_zero();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::MeshRange;
    use std::sync::Arc;

    fn mesh(tris: Range<u32>, verts: Range<u32>) -> Mesh {
        Mesh {
            name: String::new(),
            color: [1.0; 3],
            tris,
            verts,
        }
    }

    /// Two quads (one static, one moving) and a mesh with a triangle that reaches into another
    /// mesh's vertices: the kept normals equal one whole pass bit for bit every frame, only the
    /// moved mesh is recomputed, and dependent meshes are recomputed whole.
    #[test]
    fn kept_normals_equal_a_whole_pass_and_skip_static_meshes() {
        let quad = |o: f32| {
            [
                [0.0, 0.0, o],
                [1.0, 0.0, o],
                [1.0, 1.0, o + 0.3],
                [0.0, 1.0, o],
            ]
            .map(Vec3A::from)
        };
        let tris: Arc<[[u32; 3]]> = vec![[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]].into();
        let ranges: Arc<[MeshRange]> = vec![
            MeshRange {
                first_tri: 0,
                mesh: 0,
            },
            MeshRange {
                first_tri: 2,
                mesh: 1,
            },
        ]
        .into();
        let meshes = [mesh(0..2, 0..4), mesh(2..4, 4..8)];
        let mut kept = VertexNormals::default();
        for f in 0..4 {
            let mut pos: Vec<Vec3A> = quad(0.0).into_iter().chain(quad(2.0)).collect();
            pos[6].z += f as f32 * 0.25;
            let frame = Frame::new(f as f32, pos, tris.clone(), ranges.clone()).unwrap();
            let done = kept.update_computed(&frame, &meshes);
            assert_eq!(done, if f == 0 { 2 } else { 1 }, "frame {f}");
            let mut whole = vec![Vec3A::ZERO; frame.positions().len()];
            accumulate(&frame, 0..frame.len(), 0..whole.len(), &mut whole);
            let bits = |v: &[Vec3A]| {
                v.iter()
                    .map(|n| n.to_array().map(f32::to_bits))
                    .collect::<Vec<_>>()
            };
            assert_eq!(bits(kept.get()), bits(&whole), "frame {f}");
        }
        // Mesh 1's second triangle uses vertex 0 of mesh 0: not independent.
        let tangled: Arc<[[u32; 3]]> = vec![[0, 1, 2], [0, 2, 3], [4, 5, 6], [0, 6, 7]].into();
        let pos: Vec<Vec3A> = quad(0.0).into_iter().chain(quad(2.0)).collect();
        let frame = Frame::new(0.0, pos, tangled, ranges).unwrap();
        let mut t = VertexNormals::default();
        assert_eq!(t.update_computed(&frame, &meshes), 1);
        assert_eq!(t.update_computed(&frame, &meshes), 1);
    }
}
