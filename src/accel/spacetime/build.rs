//! The per-cluster kd-tree over space-time boxes, built once: the kd-tree issue's SAH builder
//! (Wald & Havran 2006, O(N log N) event sweep; `K_T = 15`, `K_I = 20`, empty-space factor 0.8)
//! with boxes as primitives, a box clipped to a voxel as `B ∩ V` (its "perfect split").
//!
//! This module only adapts [`crate::accel::kdtree::KdTree`] to a cluster: it builds over the
//! cluster's members and rewrites the leaf references to scene-wide triangle ids, so traversal
//! reads nodes and ids without an indirection.

use crate::accel::kdtree::{KdBuildScratch, KdNode, KdParams, KdPrimitives, KdTree as SahKdTree};
use crate::error::Result;
use crate::math::Aabb;

/// A node (the kd-tree's 8-byte node): children adjacent at `child`, `child + 1`.
pub(crate) type Node = KdNode;

/// A cluster's tree: nodes, scene-wide triangle ids of the leaves, and the root box; nothing
/// else. The builder's scratch belongs to whoever rebuilds ([`KdTree::rebuild`]); a tree built
/// once ([`KdTree::build`]) drops it.
#[derive(Clone, Debug, Default)]
pub struct KdTree {
    pub nodes: Vec<Node>,
    pub refs: Vec<u32>,
    pub bounds: Aabb,
}

/// The boxes `boxes[i]` for `i` in `items`, as kd-tree primitives `0..items.len()`.
struct Members<'a> {
    boxes: &'a [Aabb],
    items: &'a [u32],
}

impl KdPrimitives for Members<'_> {
    fn len(&self) -> usize {
        self.items.len()
    }
    #[inline]
    fn bounds(&self, i: u32) -> Option<Aabb> {
        let b = *self.boxes.get(*self.items.get(i as usize)? as usize)?;
        (b.is_finite() && b.is_valid()).then_some(b)
    }
    fn clip(&self, i: u32, voxel: &Aabb) -> Option<Aabb> {
        let b = self.bounds(i)?.intersection(*voxel);
        b.is_valid().then_some(b)
    }
}

impl KdTree {
    /// Builds the tree over `boxes[i]` for `i` in `items` (empty or invalid boxes are left out),
    /// its buffers trimmed to their length: it is kept for the whole animation.
    pub fn build(boxes: &[Aabb], items: &[u32]) -> Result<Self> {
        let mut t = KdTree::default();
        t.rebuild(boxes, items, &mut KdBuildScratch::default())?;
        t.nodes.shrink_to_fit();
        t.refs.shrink_to_fit();
        Ok(t)
    }

    /// Rebuilds in place, reusing the tree's buffers and the builder's `scratch` (left empty
    /// on an error).
    pub fn rebuild(
        &mut self,
        boxes: &[Aabb],
        items: &[u32],
        scratch: &mut KdBuildScratch,
    ) -> Result<()> {
        let (nodes, refs) = (
            std::mem::take(&mut self.nodes),
            std::mem::take(&mut self.refs),
        );
        self.bounds = Aabb::EMPTY;
        let mut tree = SahKdTree::with_buffers(nodes, refs);
        tree.rebuild_with(&Members { boxes, items }, &KdParams::default(), scratch)?;
        let (nodes, mut refs, bounds) = tree.into_parts();
        // The builder's references are member indices: make them scene-wide triangle ids.
        for r in &mut refs {
            *r = items[*r as usize];
        }
        (self.nodes, self.refs, self.bounds) = (nodes, refs, bounds);
        Ok(())
    }

    /// The scene-wide triangle ids of leaf `node`.
    #[inline]
    pub fn leaf_refs(&self, node: &Node) -> &[u32] {
        let first = node.first() as usize;
        &self.refs[first..first + node.count() as usize]
    }

    /// Bytes held (nodes and ids; the builder's scratch is not counted).
    pub fn memory_bytes(&self) -> usize {
        self.nodes.capacity() * std::mem::size_of::<Node>() + self.refs.capacity() * 4
    }
}

/// `n` boxes from `rng` with centres uniform in `[0, 10)³` and half-extents uniform in
/// `[0, half)³` (test scenes for the cluster trees).
#[cfg(test)]
pub(super) fn random_boxes(
    rng: &mut crate::scene::procedural::Rng,
    n: usize,
    half: f32,
) -> Vec<Aabb> {
    use glam::Vec3A;
    let mut r = || rng.f32();
    (0..n)
        .map(|_| {
            let c = Vec3A::new(r(), r(), r()) * 10.0;
            let e = Vec3A::new(r(), r(), r()) * half;
            Aabb::new(c - e, c + e)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_box_is_in_every_leaf_it_overlaps() {
        let boxes = random_boxes(&mut crate::scene::procedural::Rng::new(7), 2000, 0.3);
        let items: Vec<u32> = (0..boxes.len() as u32).collect();
        let t = KdTree::build(&boxes, &items).unwrap();
        assert!(t.nodes.len() > 100);
        // Walk all leaves with their voxels.
        let mut stack = vec![(0usize, t.bounds)];
        let mut seen = vec![false; boxes.len()];
        while let Some((n, v)) = stack.pop() {
            let node = t.nodes[n];
            if node.is_leaf() {
                let here: std::collections::HashSet<u32> =
                    t.leaf_refs(&node).iter().copied().collect();
                for (i, b) in boxes.iter().enumerate() {
                    let c = b.intersection(v);
                    let overlaps_inside = (0..3).all(|a| c.min[a] < c.max[a]);
                    if overlaps_inside {
                        assert!(here.contains(&(i as u32)), "box {i} missing from a leaf");
                    }
                    if here.contains(&(i as u32)) {
                        seen[i] = true;
                    }
                }
            } else {
                let (a, s) = (node.axis(), node.split());
                let mut l = v;
                l.max[a] = s;
                let mut r = v;
                r.min[a] = s;
                stack.push((node.child() as usize, l));
                stack.push((node.child() as usize + 1, r));
            }
        }
        assert!(seen.iter().all(|&x| x));
    }
}
