//! Structural checks of a built kd-tree ([`KdTree::validate`]).

use super::build::KdPrimitives;
use super::node::{split_voxel, KdTree};
use crate::error::{Error, Result};
use crate::math::Aabb;

fn bad(msg: String) -> Error {
    Error::InvalidScene(format!("kd-tree invariant violated: {msg}"))
}

/// True when primitive box `b` (already clipped to `v`) must be referenced by a leaf with voxel
/// `v`: on every axis it overlaps the open interior of `v`, or lies flat strictly inside it, or
/// `v` itself is flat there. A box touching `v` only in a face plane is served by the cell on
/// the other side of that plane (and a primitive lying in a split plane by the side the SAH
/// chose), so it is not required here.
fn required(b: &Aabb, v: &Aabb) -> bool {
    (0..3).all(|k| {
        if v.min[k] == v.max[k] {
            true
        } else if b.min[k] == b.max[k] {
            b.min[k] > v.min[k] && b.min[k] < v.max[k]
        } else {
            b.min[k] < v.max[k] && b.max[k] > v.min[k]
        }
    })
}

impl KdTree {
    /// Checks the build invariants against the primitives the tree was built from:
    /// node indices in range and children stored after their parent; split positions inside
    /// their node's voxel, so child voxels nest in their parent; leaf references in range;
    /// every primitive referenced from every leaf its clipped box overlaps (see
    /// `required` in the source for the precise boundary rule), and every primitive with
    /// bounds referenced at least once.
    pub fn validate<P: KdPrimitives>(&self, prims: &P) -> Result<()> {
        let n = prims.len();
        if self.nodes.is_empty() {
            return if (0..n as u32).any(|i| prims.bounds(i).is_some()) {
                Err(bad("no nodes but primitives with bounds".into()))
            } else {
                Ok(())
            };
        }
        let mut all: Vec<u32> = Vec::new();
        let mut bounds = Aabb::EMPTY;
        for i in 0..n as u32 {
            if let Some(b) = prims.bounds(i) {
                all.push(i);
                bounds = bounds.union(b);
            }
        }
        if bounds != self.bounds {
            return Err(bad(format!(
                "root box {:?} is not the union of primitive bounds {:?}",
                self.bounds, bounds
            )));
        }
        let mut seen = vec![false; n];
        // (node, voxel, depth, candidate primitives whose clip to the voxel is not empty)
        let mut stack = vec![(0u32, self.bounds, 0u32, all)];
        while let Some((ni, v, depth, cand)) = stack.pop() {
            let node = self
                .nodes
                .get(ni as usize)
                .ok_or_else(|| bad(format!("node index {ni} out of range")))?;
            if depth > self.depth {
                return Err(bad(format!("node {ni} deeper than the recorded depth")));
            }
            if node.is_leaf() {
                let f = node.first() as usize;
                let refs = self
                    .refs
                    .get(f..f + node.count() as usize)
                    .ok_or_else(|| bad(format!("leaf {ni} references out of range")))?;
                for &r in refs {
                    if r as usize >= n {
                        return Err(bad(format!("leaf {ni} references primitive {r} >= {n}")));
                    }
                    seen[r as usize] = true;
                }
                for &c in &cand {
                    if let Some(b) = prims.clip(c, &v) {
                        if required(&b, &v) && !refs.contains(&c) {
                            return Err(bad(format!(
                                "primitive {c} (clipped box {b:?}) overlaps leaf {ni} (voxel {v:?}) but is not referenced"
                            )));
                        }
                    }
                }
                continue;
            }
            let (k, p) = (node.axis(), node.split());
            if !(p > v.min[k] && p < v.max[k]) {
                return Err(bad(format!(
                    "node {ni} splits axis {k} at {p} outside its voxel {:?}",
                    v
                )));
            }
            let c = node.child();
            if c <= ni || c as usize + 1 >= self.nodes.len() {
                return Err(bad(format!("node {ni} has children at {c}")));
            }
            let (vl, vr) = split_voxel(&v, k, p);
            for (ci, cv) in [(c, vl), (c + 1, vr)] {
                if !v.contains_box(&cv) {
                    return Err(bad(format!("child voxel of node {ni} not nested")));
                }
                let sub: Vec<u32> = cand
                    .iter()
                    .copied()
                    .filter(|&i| prims.clip(i, &cv).is_some())
                    .collect();
                stack.push((ci, cv, depth + 1, sub));
            }
        }
        for i in 0..n as u32 {
            if prims.bounds(i).is_some() && !seen[i as usize] {
                return Err(bad(format!("primitive {i} is not referenced by any leaf")));
            }
        }
        Ok(())
    }
}
