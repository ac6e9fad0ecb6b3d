//! OBJ face corners to per-vertex attributes, and the animation that carries an OBJ's normals.
//!
//! An OBJ face corner `v/vt/vn` names a position, a texture coordinate and a normal
//! independently (Wavefront OBJ, "Vertex data" and "f"), so one position may be drawn with
//! several texture coordinates (a uv seam) or normals (a crease). **We split vertices**: the
//! first `(vt, vn)` pair met at a position keeps the original vertex, and each further distinct
//! pair appends a copy of it at the end of its object's vertex block. Files without `vt`/`vn`,
//! and positions whose corners all agree, keep their vertices and indices unchanged. The split
//! keeps one per-vertex layout for glTF and OBJ ([`Appearance::uv`](crate::Appearance), the
//! frame's normal buffer) and costs nothing at a hit; the structures only see copies at the very
//! same coordinates, so the watertight edge tests, and exactness, are unchanged. The copies share
//! their original's computed normal ([`Animation::normal_weld`]), so area-weighted normals stay
//! smooth across a uv seam.
//!
//! Known limit: tobj fills a corner without `vn` in a file that has normals with the previous
//! corner's normal (or the file's first); such mixed objects shade with those normals.

use crate::scene::{Animation, Keyframes, MeshMotion, MotionKind};
use glam::{Mat4, Vec3A};
use std::collections::HashMap;
use std::sync::Arc;

/// No attribute index.
pub(crate) const NONE: u32 = u32::MAX;

/// One object's vertices after the split.
#[derive(Debug, Default, PartialEq)]
pub(crate) struct Corners {
    /// The object-local position of every vertex (`0..nv` first, then the copies).
    pub src: Vec<u32>,
    /// Triangle corners as object-local vertex indices.
    pub indices: Vec<u32>,
    /// Per vertex, its texture coordinate and normal index ([`NONE`] when it has none).
    pub vt: Vec<u32>,
    pub vn: Vec<u32>,
}

/// Splits the `nv` positions of an object whose corners are `indices` (in range), with
/// per-corner texture coordinate indices `vt` and normal indices `vn` (each empty, or one per
/// corner), as the module docs say.
pub(crate) fn split(nv: usize, indices: &[u32], vt: &[u32], vn: &[u32]) -> Corners {
    let per_corner = |a: &[u32]| a.len() == indices.len();
    let (vt, vn) = (per_corner(vt).then_some(vt), per_corner(vn).then_some(vn));
    let mut c = Corners {
        src: (0..nv as u32).collect(),
        indices: Vec::with_capacity(indices.len()),
        vt: vec![NONE; nv],
        vn: vec![NONE; nv],
    };
    let mut seen = vec![false; nv];
    let mut copies: HashMap<(u32, u32, u32), u32> = HashMap::new();
    for (k, &p) in indices.iter().enumerate() {
        let key = (vt.map_or(NONE, |a| a[k]), vn.map_or(NONE, |a| a[k]));
        let v = if !std::mem::replace(&mut seen[p as usize], true) {
            (c.vt[p as usize], c.vn[p as usize]) = key;
            p
        } else if (c.vt[p as usize], c.vn[p as usize]) == key {
            p
        } else {
            let next = c.src.len() as u32;
            *copies.entry((p, key.0, key.1)).or_insert_with(|| {
                c.src.push(p);
                c.vt.push(key.0);
                c.vn.push(key.1);
                next
            })
        };
        c.indices.push(v);
    }
    c
}

/// An OBJ scene's motion with its file normals (`vn`) and the weld of split vertices.
pub(crate) struct ObjAnimation {
    /// The positions (static or keyframed).
    pub positions: Arc<dyn Animation>,
    /// Unit normals of every vertex at the key times of `positions` (one key for a single
    /// file), interpolated linearly and renormalised; `None` when no object has any.
    pub normals: Option<Keyframes>,
    /// Which meshes have file normals, and their vertex ranges.
    pub normal_meshes: Vec<bool>,
    pub mesh_verts: Vec<std::ops::Range<u32>>,
    /// Every vertex's original (split copies name the vertex they copy); empty: no split.
    pub weld: Vec<u32>,
}

impl Animation for ObjAnimation {
    fn vertex_count(&self) -> usize {
        self.positions.vertex_count()
    }
    fn evaluate(&self, t: f32, out: &mut [Vec3A]) {
        self.positions.evaluate(t, out)
    }
    fn motion(&self) -> MotionKind {
        self.positions.motion()
    }
    fn linear_keys(&self) -> Option<&[f32]> {
        self.positions.linear_keys()
    }
    fn mesh_motion(&self) -> Option<&[MeshMotion]> {
        self.positions.mesh_motion()
    }
    fn object_positions(&self, mesh: usize) -> Option<&[Vec3A]> {
        self.positions.object_positions(mesh)
    }
    fn mesh_transforms(&self, t: f32, out: &mut [Mat4]) -> bool {
        self.positions.mesh_transforms(t, out)
    }
    fn normal_meshes(&self) -> Option<&[bool]> {
        self.normals.as_ref().map(|_| &self.normal_meshes[..])
    }
    fn evaluate_normals(&self, t: f32, out: &mut [Vec3A]) {
        let Some(keys) = &self.normals else { return };
        for (r, _) in self
            .mesh_verts
            .iter()
            .zip(&self.normal_meshes)
            .filter(|m| *m.1)
        {
            let r = r.start as usize..r.end as usize;
            if let Some(dst) = out.get_mut(r.clone()) {
                keys.evaluate_range(t, r, dst);
                for n in dst {
                    *n = n.normalize_or_zero();
                }
            }
        }
    }
    fn normal_weld(&self) -> Option<&[u32]> {
        (!self.weld.is_empty()).then_some(&self.weld[..])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Corners that agree share a vertex; a second uv or normal at a position makes one copy
    /// per distinct pair, appended in first-use order; no attributes change nothing.
    #[test]
    fn vertices_split_only_where_corners_disagree() {
        let idx = [0, 1, 2, 2, 1, 3, 0, 2, 3];
        let plain = split(4, &idx, &[], &[]);
        assert_eq!(plain.indices, idx);
        assert_eq!(plain.src, vec![0, 1, 2, 3]);
        // Position 2 is drawn with uv 2 (first), then uv 5 twice; position 0 agrees.
        let vt = [0, 1, 2, 5, 1, 3, 0, 5, 3];
        let c = split(4, &idx, &vt, &[]);
        assert_eq!(c.src, vec![0, 1, 2, 3, 2]);
        assert_eq!(c.indices, vec![0, 1, 2, 4, 1, 3, 0, 4, 3]);
        assert_eq!(c.vt, vec![0, 1, 2, 3, 5]);
        assert_eq!(c.vn, vec![NONE; 5]);
        // A normal differing at position 0 splits it too.
        let vn = [7, 0, 0, 0, 0, 0, 8, 0, 0];
        let c = split(4, &idx, &vt, &vn);
        assert_eq!(c.src, vec![0, 1, 2, 3, 2, 0]);
        assert_eq!(c.vn[5], 8);
        assert_eq!(c.indices[6], 5);
    }
}
