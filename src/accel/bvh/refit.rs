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
//!
//! A tree over a whole frame keeps the positions it was last refitted to ([`FrameStamp`]): a
//! frame whose positions are bit for bit those, over the same index buffer, has the same boxes,
//! vertex copy and cost (all are functions of the gathered vertices only), so its refit is
//! skipped (a static scene, or a clip holding still).

use super::node::{Node4, EMPTY};
use super::Bvh;
use crate::math::Aabb;
use crate::scene::Frame;
use glam::Vec3A;
use rayon::prelude::*;
use std::sync::Arc;

/// Triangles per parallel gather task.
const GATHER_CHUNK: usize = 8192;

impl Bvh {
    /// Recomputes every box from `frame`'s vertices and the SAH cost. Returns `false` (boxes
    /// unusable, rebuild needed) when a triangle in the tree has a non-finite vertex or a
    /// triangle left out at the build (non-finite then) has become finite.
    pub(crate) fn refit_boxes(&mut self, frame: &Frame) -> bool {
        self.stamp.clear();
        let n = self.ids.len();
        self.verts.resize(n, [Vec3A::ZERO; 3]);
        if self.ids.iter().any(|&i| i as usize >= frame.len()) {
            return false;
        }
        // Every position finite: every triangle is, and the gather needs no per-vertex check.
        let all_finite = frame.positions().iter().all(|p| p.is_finite());
        let finite = self
            .verts
            .par_chunks_mut(GATHER_CHUNK)
            .zip(self.ids.par_chunks(GATHER_CHUNK))
            .map(|(vs, ids)| {
                if all_finite {
                    for (v, &id) in vs.iter_mut().zip(ids) {
                        *v = frame.tri(id);
                    }
                    return true;
                }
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
        if self.subset.is_none() {
            self.stamp.record(frame);
        }
        true
    }

    /// True when `frame` is the one the tree was last refitted to (see [`FrameStamp`]): its
    /// refit would change nothing.
    pub(crate) fn refitted_to(&self, frame: &Frame) -> bool {
        self.stamp.matches(frame)
    }
}

/// The positions and index buffer of the frame a whole-frame tree was last refitted to (empty:
/// none, or a subset tree, which keeps no copy of the whole frame).
#[derive(Debug, Default)]
pub(crate) struct FrameStamp {
    positions: Vec<Vec3A>,
    triangles: Option<Arc<[[u32; 3]]>>,
}

impl FrameStamp {
    /// Forgets the frame (the tree is being changed).
    pub(crate) fn clear(&mut self) {
        self.positions.clear();
        self.triangles = None;
    }

    /// Remembers `frame` as the one the tree now fits.
    fn record(&mut self, frame: &Frame) {
        self.positions.clear();
        self.positions.extend_from_slice(frame.positions());
        self.triangles = Some(frame.triangles().clone());
    }

    /// `frame` has the recorded index buffer (the same allocation) and positions of the same
    /// bits (x, y and z; the padding lane is not read).
    pub(crate) fn matches(&self, frame: &Frame) -> bool {
        let same_tris = self
            .triangles
            .as_ref()
            .is_some_and(|t| Arc::ptr_eq(t, frame.triangles()));
        let bits = |p: &Vec3A| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
        same_tris
            && self.positions.len() == frame.positions().len()
            && self
                .positions
                .iter()
                .zip(frame.positions())
                .all(|(a, b)| bits(a) == bits(b))
    }

    /// Bytes held.
    pub(crate) fn memory_bytes(&self) -> usize {
        self.positions.capacity() * std::mem::size_of::<Vec3A>()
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
/// child before its parent) and returns the SAH cost. The root's subtrees are contiguous
/// ranges of the pre-order array and are refitted in parallel.
fn refit_nodes(nodes: &mut [Node4], verts: &[[Vec3A; 3]]) -> f32 {
    let Some(root) = nodes.first().copied() else {
        return 0.0;
    };
    // The root's inner children, by position: subtree `k` spans `starts[k]..starts[k + 1]`.
    let mut starts: Vec<usize> = (0..4)
        .filter(|&j| root.link[j] != EMPTY && root.count[j] == 0)
        .map(|j| root.link[j] as usize)
        .collect();
    starts.sort_unstable();
    let mut sum = 0.0f64;
    if nodes.len() >= PAR_NODES && starts.len() > 1 && starts[0] == 1 {
        let mut slices = Vec::with_capacity(starts.len());
        let mut rest = &mut nodes[1..];
        for k in 0..starts.len() {
            let len = match starts.get(k + 1) {
                Some(&next) => next - starts[k],
                None => rest.len(),
            };
            let (head, tail) = std::mem::take(&mut rest).split_at_mut(len);
            slices.push((starts[k], head));
            rest = tail;
        }
        sum += slices
            .par_iter_mut()
            .map(|(base, sub)| refit_range(sub, *base, verts))
            .sum::<f64>();
        // The root last, from its subtrees' boxes.
        let (head, tail) = nodes.split_at_mut(1);
        refit_node(&mut head[0], tail, 1, verts, &mut sum);
    } else {
        sum = refit_range(nodes, 0, verts);
    }
    let root = nodes[0].bounds().surface_area() as f64;
    if root > 0.0 {
        (sum / root) as f32
    } else {
        0.0
    }
}

/// Refits the four child boxes of `node` from its leaves' vertices and from `tail`, the nodes
/// after it (node `link` of the tree is `tail[link - first]`, `first` being the tree index of
/// `tail[0]`); adds its share of the SAH sum to `sum`, child by child.
#[inline]
fn refit_node(node: &mut Node4, tail: &[Node4], first: usize, verts: &[[Vec3A; 3]], sum: &mut f64) {
    for j in 0..4 {
        let link = node.link[j];
        if link == EMPTY {
            continue;
        }
        let c = node.count[j] as usize;
        let b = if c > 0 {
            leaf_box(&verts[link as usize..link as usize + c])
        } else {
            tail[link as usize - first].bounds()
        };
        node.set_box(j, &b);
        *sum += b.surface_area() as f64 * c.max(1) as f64;
    }
}

/// Trees of at least this many nodes refit their root's subtrees in parallel.
const PAR_NODES: usize = 4096;

/// The backward refit pass over `nodes`, the nodes `base..base + nodes.len()` of the tree (a
/// whole subtree: every inner child link points into the range); returns its share of the SAH
/// sum.
fn refit_range(nodes: &mut [Node4], base: usize, verts: &[[Vec3A; 3]]) -> f64 {
    let mut sum = 0.0f64;
    for i in (0..nodes.len()).rev() {
        let (head, tail) = nodes.split_at_mut(i + 1);
        refit_node(&mut head[i], tail, base + i + 1, verts, &mut sum);
    }
    sum
}
