//! SAH kd-tree over axis-aligned boxes (the space-time boxes of one cluster), built once.
//!
//! Binned surface-area heuristic (MacDonald & Booth 1990; Wald & Havran 2006 for the cost model):
//! a split at plane `s` of voxel `V` costs `K_T + K_I·(SA(V_L)/SA(V)·N_L + SA(V_R)/SA(V)·N_R)`,
//! times 0.8 when one side is empty; a node becomes a leaf when no split is cheaper than
//! `K_I·N` or at the depth limit `8 + 1.3·log₂N`. A box is clipped to the voxel (`B ∩ V`, the
//! "perfect split" of a box) and goes left when `min < s` (or it is flat in `s`), right when
//! `max > s`. Candidate planes are the 32 bin boundaries per axis; counts are exact for them.
//!
//! Node: 8 bytes. Inner: `split: f32`, `word = child << 2 | axis` with the two children adjacent
//! at `child`, `child + 1`. Leaf: `count`, `word = first_ref << 2 | 3`.

use crate::math::Aabb;

/// Traversal step cost.
pub const K_T: f32 = 15.0;
/// Box (triangle) test cost.
pub const K_I: f32 = 20.0;
/// Cost factor of a split with an empty side.
pub const EMPTY_BONUS: f32 = 0.8;
const BINS: usize = 32;

/// A kd-tree node (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct Node {
    a: u32,
    word: u32,
}
const _: () = assert!(std::mem::size_of::<Node>() == 8);

impl Node {
    fn inner(axis: usize, split: f32, child: u32) -> Self {
        Self {
            a: split.to_bits(),
            word: (child << 2) | axis as u32,
        }
    }
    fn leaf(first: u32, count: u32) -> Self {
        Self {
            a: count,
            word: (first << 2) | 3,
        }
    }
    /// True for a leaf.
    #[inline]
    pub fn is_leaf(&self) -> bool {
        self.word & 3 == 3
    }
    /// Split axis of an inner node.
    #[inline]
    pub fn axis(&self) -> usize {
        (self.word & 3) as usize
    }
    /// Split position of an inner node.
    #[inline]
    pub fn split(&self) -> f32 {
        f32::from_bits(self.a)
    }
    /// Index of the left child (the right one follows it).
    #[inline]
    pub fn child(&self) -> usize {
        (self.word >> 2) as usize
    }
    /// Range of a leaf in the reference array.
    #[inline]
    pub fn refs(&self) -> std::ops::Range<usize> {
        let f = (self.word >> 2) as usize;
        f..f + self.a as usize
    }
}

/// A kd-tree over boxes: nodes, leaf references (indices into the item list given to
/// [`KdTree::build`]) and the root box.
#[derive(Clone, Debug, Default)]
pub struct KdTree {
    pub nodes: Vec<Node>,
    pub refs: Vec<u32>,
    pub bounds: Aabb,
}

struct Work {
    /// (item, clipped box) for the current node.
    items: Vec<(u32, Aabb)>,
}

impl KdTree {
    /// Builds the tree over `boxes[i]` for `i` in `items` (empty or invalid boxes are left out).
    pub fn build(boxes: &[Aabb], items: &[u32]) -> Self {
        let mut t = KdTree::default();
        t.rebuild(boxes, items);
        t
    }

    /// Rebuilds in place, reusing the node and reference buffers.
    pub fn rebuild(&mut self, boxes: &[Aabb], items: &[u32]) {
        self.nodes.clear();
        self.refs.clear();
        let list: Vec<(u32, Aabb)> = items
            .iter()
            .filter_map(|&i| {
                let b = boxes[i as usize];
                (b.is_valid() && b.is_finite()).then_some((i, b))
            })
            .collect();
        self.bounds = list.iter().fold(Aabb::EMPTY, |a, (_, b)| a.union(*b));
        self.nodes.push(Node::leaf(0, 0));
        if list.is_empty() {
            return;
        }
        let n = list.len() as f32;
        let max_depth = (8.0 + 1.3 * n.log2()).ceil() as u32;
        self.recurse(0, self.bounds, Work { items: list }, 0, max_depth);
    }

    /// Bytes held.
    pub fn memory_bytes(&self) -> usize {
        self.nodes.capacity() * std::mem::size_of::<Node>() + self.refs.capacity() * 4
    }

    fn recurse(&mut self, node: usize, voxel: Aabb, w: Work, depth: u32, max_depth: u32) {
        let n = w.items.len();
        let split = if depth < max_depth && n > 1 {
            best_split(&voxel, &w.items)
        } else {
            None
        };
        let Some((axis, s)) = split else {
            let first = self.refs.len() as u32;
            self.refs.extend(w.items.iter().map(|(i, _)| *i));
            self.nodes[node] = Node::leaf(first, n as u32);
            return;
        };
        let mut left = Vec::new();
        let mut right = Vec::new();
        for &(i, b) in &w.items {
            let (lo, hi) = (b.min[axis], b.max[axis]);
            if lo < s || (lo == s && hi == s) {
                let mut c = b;
                c.max[axis] = c.max[axis].min(s);
                left.push((i, c));
            }
            if hi > s {
                let mut c = b;
                c.min[axis] = c.min[axis].max(s);
                right.push((i, c));
            }
        }
        let child = self.nodes.len();
        self.nodes.push(Node::leaf(0, 0));
        self.nodes.push(Node::leaf(0, 0));
        self.nodes[node] = Node::inner(axis, s, child as u32);
        let mut lv = voxel;
        lv.max[axis] = s;
        let mut rv = voxel;
        rv.min[axis] = s;
        drop(w);
        self.recurse(child, lv, Work { items: left }, depth + 1, max_depth);
        self.recurse(child + 1, rv, Work { items: right }, depth + 1, max_depth);
    }
}

fn area(e: [f32; 3]) -> f32 {
    2.0 * (e[0] * e[1] + e[1] * e[2] + e[2] * e[0])
}

/// The cheapest binned SAH split of `voxel`, if any is cheaper than a leaf.
fn best_split(voxel: &Aabb, items: &[(u32, Aabb)]) -> Option<(usize, f32)> {
    let n = items.len();
    let sa = voxel.surface_area();
    if sa.is_nan() || sa <= 0.0 {
        return None;
    }
    let leaf_cost = K_I * n as f32;
    let mut best: Option<(f32, usize, f32)> = None;
    let ext = voxel.extent();
    for axis in 0..3 {
        let (v0, v1) = (voxel.min[axis], voxel.max[axis]);
        let len = v1 - v0;
        if len.is_nan() || len <= 0.0 {
            continue;
        }
        // starts[b]: boxes whose min falls in bin b; ends[b]: boxes whose max falls in bin b.
        let mut starts = [0u32; BINS];
        let mut ends = [0u32; BINS];
        let scale = BINS as f32 / len;
        let bin = |x: f32| (((x - v0) * scale) as usize).min(BINS - 1);
        for (_, b) in items {
            starts[bin(b.min[axis])] += 1;
            ends[bin(b.max[axis])] += 1;
        }
        // Plane j (1..BINS) between bins j-1 and j: left = boxes starting before it, right =
        // boxes ending at or after it (an estimate at the bin edges).
        let mut nl = 0u32;
        let mut nr = n as u32;
        let (e1, e2) = ((axis + 1) % 3, (axis + 2) % 3);
        for j in 1..BINS {
            nl += starts[j - 1];
            nr -= ends[j - 1];
            let s = v0 + len * j as f32 / BINS as f32;
            if !(s > v0 && s < v1) {
                continue;
            }
            let mut le = [0.0; 3];
            le[axis] = s - v0;
            le[(axis + 1) % 3] = ext[e1];
            le[(axis + 2) % 3] = ext[e2];
            let mut re = le;
            re[axis] = v1 - s;
            let mut c = K_T + K_I * (area(le) / sa * nl as f32 + area(re) / sa * nr as f32);
            if nl == 0 || nr == 0 {
                c *= EMPTY_BONUS;
            }
            if c < best.map_or(leaf_cost, |b| b.0) {
                best = Some((c, axis, s));
            }
        }
    }
    best.map(|(_, a, s)| (a, s))
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3A;

    #[test]
    fn every_box_is_in_every_leaf_it_overlaps() {
        let mut s = 7u64;
        let mut r = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 40) as f32 / (1u64 << 24) as f32
        };
        let boxes: Vec<Aabb> = (0..2000)
            .map(|_| {
                let c = Vec3A::new(r(), r(), r()) * 10.0;
                let e = Vec3A::new(r(), r(), r()) * 0.3;
                Aabb::new(c - e, c + e)
            })
            .collect();
        let items: Vec<u32> = (0..boxes.len() as u32).collect();
        let t = KdTree::build(&boxes, &items);
        assert!(t.nodes.len() > 100);
        // Walk all leaves with their voxels.
        let mut stack = vec![(0usize, t.bounds)];
        let mut seen = vec![false; boxes.len()];
        while let Some((n, v)) = stack.pop() {
            let node = t.nodes[n];
            if node.is_leaf() {
                let here: std::collections::HashSet<u32> =
                    t.refs[node.refs()].iter().copied().collect();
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
                stack.push((node.child(), l));
                stack.push((node.child() + 1, r));
            }
        }
        assert!(seen.iter().all(|&x| x));
    }
}
