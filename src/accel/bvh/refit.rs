//! Refit: the tree's topology kept, its boxes recomputed bottom-up from the frame's vertices
//! (Wald, Boulos, Shirley 2007, §4: refitting a BVH to a deformed mesh is one O(N) pass), and the
//! refitted tree's SAH cost
//!
//! `C = (Σ_inner SA(n)·C_T + Σ_leaf SA(l)·|l|·C_I) / SA(root)`
//!
//! with `C_T = C_I = 1`, the quantity whose growth since the last build triggers a rebuild
//! (`BvhAccel`'s threshold, measured in docs/bvh.md).
//!
//! The leaf-ordered vertex copy (`verts`) is refreshed here too, so traversal reads a leaf's
//! triangles from one contiguous run instead of through the index buffer.

use super::node::{Node4, EMPTY};
use super::Bvh;
use crate::math::Aabb;
use crate::scene::Frame;
use glam::Vec3A;
use rayon::prelude::*;

/// Triangles per parallel gather task.
const GATHER_CHUNK: usize = 8192;

impl Bvh {
    /// Recomputes every box from `frame`'s vertices and the SAH cost. Returns `false` (boxes
    /// unusable, rebuild needed) when a triangle in the tree has a non-finite vertex or a
    /// triangle left out at the build (non-finite then) has become finite.
    pub(crate) fn refit_boxes(&mut self, frame: &Frame) -> bool {
        let n = self.ids.len();
        self.verts.resize(n, [Vec3A::ZERO; 3]);
        if self.ids.iter().any(|&i| i as usize >= frame.len()) {
            return false;
        }
        let finite = self
            .verts
            .par_chunks_mut(GATHER_CHUNK)
            .zip(self.ids.par_chunks(GATHER_CHUNK))
            .map(|(vs, ids)| {
                let mut ok = true;
                for (v, &id) in vs.iter_mut().zip(ids) {
                    *v = frame.tri(id);
                    ok &= v[0].is_finite() && v[1].is_finite() && v[2].is_finite();
                }
                ok
            })
            .reduce(|| true, |a, b| a && b);
        if !finite {
            return false;
        }
        if self.excluded.iter().any(|&i| frame.tri_bounds(i).is_some()) {
            return false;
        }
        self.cost = refit_nodes(&mut self.nodes, &self.verts);
        true
    }
}

/// The box of a leaf's triangles.
#[inline]
fn leaf_box(tris: &[[Vec3A; 3]]) -> Aabb {
    let mut lo = Vec3A::INFINITY;
    let mut hi = Vec3A::NEG_INFINITY;
    for t in tris {
        lo = lo.min(t[0]).min(t[1]).min(t[2]);
        hi = hi.max(t[0]).max(t[1]).max(t[2]);
    }
    Aabb::new(lo, hi)
}

/// Refits the nodes (children have larger indices than parents, so a backward pass sees every
/// child before its parent) and returns the SAH cost.
fn refit_nodes(nodes: &mut [Node4], verts: &[[Vec3A; 3]]) -> f32 {
    let mut sum = 0.0f64;
    for i in (0..nodes.len()).rev() {
        let (head, tail) = nodes.split_at_mut(i + 1);
        let node = &mut head[i];
        for j in 0..4 {
            let link = node.link[j];
            if link == EMPTY {
                continue;
            }
            let c = node.count[j] as usize;
            let b = if c > 0 {
                leaf_box(&verts[link as usize..link as usize + c])
            } else {
                tail[link as usize - i - 1].bounds()
            };
            node.set_box(j, &b);
            sum += b.surface_area() as f64 * c.max(1) as f64;
        }
    }
    let root = nodes.first().map_or(0.0, |n| n.bounds().surface_area()) as f64;
    if root > 0.0 {
        (sum / root) as f32
    } else {
        0.0
    }
}
