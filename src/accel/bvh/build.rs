//! Binned-SAH build of the 4-wide BVH (Wald, "On fast Construction of SAH-based Bounding Volume
//! Hierarchies", IRT 2007; algorithms.md §2, the SAH; the 4-wide collapse as in Embree: a node
//! takes its children by repeatedly splitting the child of largest surface area).
//!
//! A split of a set `S` into `L` and `R` is chosen among `BINS − 1` planes per axis over the
//! centroid bounds, minimising the surface area heuristic
//!
//! `C(L, R) = SA(L)·|L| + SA(R)·|R|`
//!
//! (constant factors cancel). A set of at most [`LEAF_MAX`] triangles becomes a leaf; a set
//! whose centroids coincide is split in the middle of its order. Every pass is O(n), and each
//! level halves the sets, so the build is O(N log N). Subtrees of at least [`PAR_MIN`]
//! triangles are built in parallel with `rayon::join` into their own node arrays, then appended
//! (indices rebased); nodes are in pre-order, so every child has a larger index than its parent
//! (the refit walks them backwards).

use super::node::Node4;
use crate::math::Aabb;
use glam::Vec3A;

/// Largest leaf.
pub(crate) const LEAF_MAX: usize = 4;
/// Bins per axis.
const BINS: usize = 32;
/// Subtrees of at least this many triangles are built in parallel.
const PAR_MIN: usize = 8192;
/// From this node depth on, sets are split in the middle of their order (halving them), so the
/// depth stays below `MEDIAN_DEPTH + 32` and the traversal stacks cannot overflow.
const MEDIAN_DEPTH: u32 = 40;
/// Entries a traversal stack needs: each level pushes at most three beyond the node popped.
pub(crate) const STACK: usize = 3 * (MEDIAN_DEPTH as usize + 33) + 4;

/// Entries a traversal stack needs for the tree `nodes` (pre-order, root first): with inner
/// nodes at most `D` links below the root, a popped node at depth `d` leaves at most three
/// siblings per level above it and pushes at most four, so `3·D + 4` (0 for an empty tree).
pub(crate) fn stack_need(nodes: &[Node4]) -> usize {
    if nodes.is_empty() {
        return 0;
    }
    let mut depth = vec![0u32; nodes.len()];
    let mut deepest = 0;
    for (i, n) in nodes.iter().enumerate() {
        let d = depth[i];
        deepest = deepest.max(d);
        for j in (0..4).filter(|&j| n.link[j] != super::node::EMPTY && !n.is_leaf(j)) {
            if let Some(c) = depth.get_mut(n.link[j] as usize) {
                *c = d + 1;
            }
        }
    }
    3 * deepest as usize + 4
}

/// A triangle being sorted into the tree: its box and id.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Prim {
    pub b: Aabb,
    pub id: u32,
}

impl Prim {
    #[inline(always)]
    fn centroid(&self) -> Vec3A {
        (self.b.min + self.b.max) * 0.5
    }
}

/// A range of the prims (`start..start + len` within the slice given to the node) and its box.
#[derive(Clone, Copy, Debug)]
struct Part {
    start: usize,
    len: usize,
    b: Aabb,
}

/// Builds the nodes over `prims` (reordered in place: leaves reference ranges of it). `base` is
/// the global index of `prims[0]`. Returns the nodes in pre-order, the root first; empty input
/// gives no node.
pub(crate) fn build(prims: &mut [Prim], base: usize) -> Vec<Node4> {
    let mut out = Vec::new();
    if prims.is_empty() {
        return out;
    }
    let b = bounds_of(prims);
    if prims.len() >= PAR_MIN && rayon::current_num_threads() > 1 {
        out = build_par(prims, base, b, 0);
    } else {
        out.reserve(prims.len() / 2 + 1);
        build_seq(prims, base, b, 0, &mut out);
    }
    out
}

fn bounds_of(prims: &[Prim]) -> Aabb {
    prims.iter().fold(Aabb::EMPTY, |a, p| a.union(p.b))
}

/// Splits the node's set into at most four parts (the largest splittable part first).
fn split4(prims: &mut [Prim], b: Aabb, depth: u32) -> ([Part; 4], usize) {
    let mut parts = [Part {
        start: 0,
        len: 0,
        b: Aabb::EMPTY,
    }; 4];
    parts[0] = Part {
        start: 0,
        len: prims.len(),
        b,
    };
    let mut n = 1;
    if prims.len() <= LEAF_MAX {
        return (parts, n);
    }
    while n < 4 {
        let pick = (0..n)
            .filter(|&i| parts[i].len > LEAF_MAX)
            .max_by(|&i, &j| {
                parts[i]
                    .b
                    .surface_area()
                    .total_cmp(&parts[j].b.surface_area())
            });
        let Some(i) = pick else { break };
        let p = parts[i];
        let set = &mut prims[p.start..p.start + p.len];
        let (mid, lb, rb) = if depth < MEDIAN_DEPTH {
            split_bins(set)
        } else {
            split_middle(set)
        };
        parts[i] = Part {
            start: p.start,
            len: mid,
            b: lb,
        };
        parts[n] = Part {
            start: p.start + mid,
            len: p.len - mid,
            b: rb,
        };
        n += 1;
    }
    (parts, n)
}

/// The set split in the middle of its order.
fn split_middle(prims: &mut [Prim]) -> (usize, Aabb, Aabb) {
    let mid = prims.len() / 2;
    (mid, bounds_of(&prims[..mid]), bounds_of(&prims[mid..]))
}

/// One binned-SAH split: returns `(mid, left box, right box)` with `0 < mid < len`, the prims
/// reordered so that `..mid` is the left side.
fn split_bins(prims: &mut [Prim]) -> (usize, Aabb, Aabb) {
    let n = prims.len();
    let cb = prims.iter().fold(Aabb::EMPTY, |a, p| a.grow(p.centroid()));
    let ext = cb.extent();
    if ext.max_element() <= 0.0 || !ext.is_finite() {
        return split_middle(prims);
    }
    let scale = Vec3A::select(
        ext.cmpgt(Vec3A::ZERO),
        Vec3A::splat(BINS as f32 * (1.0 - 1e-6)) / ext,
        Vec3A::ZERO,
    );
    let bin_of =
        |c: Vec3A, a: usize| -> usize { (((c[a] - cb.min[a]) * scale[a]) as usize).min(BINS - 1) };
    let mut boxes = [[Aabb::EMPTY; BINS]; 3];
    let mut counts = [[0usize; BINS]; 3];
    for p in prims.iter() {
        let c = p.centroid();
        for a in 0..3 {
            let k = bin_of(c, a);
            boxes[a][k] = boxes[a][k].union(p.b);
            counts[a][k] += 1;
        }
    }
    let mut best = (f32::INFINITY, 0usize, 0usize);
    for a in 0..3 {
        if scale[a] == 0.0 {
            continue;
        }
        let mut right_area = [0.0f32; BINS];
        let mut acc = Aabb::EMPTY;
        for k in (1..BINS).rev() {
            acc = acc.union(boxes[a][k]);
            right_area[k] = if acc.is_valid() {
                acc.surface_area()
            } else {
                0.0
            };
        }
        let mut acc = Aabb::EMPTY;
        let mut lc = 0usize;
        for k in 0..BINS - 1 {
            acc = acc.union(boxes[a][k]);
            lc += counts[a][k];
            let rc = n - lc;
            if lc == 0 || rc == 0 {
                continue;
            }
            let cost = acc.surface_area() * lc as f32 + right_area[k + 1] * rc as f32;
            if cost < best.0 {
                best = (cost, a, k);
            }
        }
    }
    if !best.0.is_finite() {
        return split_middle(prims);
    }
    let (_, a, k) = best;
    let mut mid = 0;
    for i in 0..n {
        if bin_of(prims[i].centroid(), a) <= k {
            prims.swap(i, mid);
            mid += 1;
        }
    }
    let lb = (0..=k).fold(Aabb::EMPTY, |acc, j| acc.union(boxes[a][j]));
    let rb = (k + 1..BINS).fold(Aabb::EMPTY, |acc, j| acc.union(boxes[a][j]));
    (mid, lb, rb)
}

/// Sequential build of the subtree over `prims` (box `b`), appended to `out` in pre-order;
/// returns the subtree root's index.
fn build_seq(prims: &mut [Prim], base: usize, b: Aabb, depth: u32, out: &mut Vec<Node4>) -> u32 {
    let me = out.len();
    out.push(Node4::default());
    let (parts, n) = split4(prims, b, depth);
    for (j, p) in parts[..n].iter().enumerate() {
        out[me].set_box(j, &p.b);
        if p.len <= LEAF_MAX {
            out[me].link[j] = (base + p.start) as u32;
            out[me].count[j] = p.len as u32;
        } else {
            let sub = &mut prims[p.start..p.start + p.len];
            let c = build_seq(sub, base + p.start, p.b, depth + 1, out);
            out[me].link[j] = c;
        }
    }
    me as u32
}

/// Parallel build: the node's parts are built as separate subtrees (in parallel), then appended.
fn build_par(prims: &mut [Prim], base: usize, b: Aabb, depth: u32) -> Vec<Node4> {
    let (parts, n) = split4(prims, b, depth);
    let mut root = Node4::default();
    // Split the prims into the parts' disjoint slices (parts are contiguous, in any order).
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by_key(|&j| parts[j].start);
    let mut slices: Vec<(usize, &mut [Prim])> = Vec::with_capacity(n);
    let mut rest = prims;
    for &j in &order {
        let (head, tail) = std::mem::take(&mut rest).split_at_mut(parts[j].len);
        slices.push((j, head));
        rest = tail;
    }
    let subs = build_parts(&mut slices, base, &parts, depth + 1);
    let mut out = vec![root];
    for (j, sub) in subs {
        let p = parts[j];
        root.set_box(j, &p.b);
        match sub {
            None => {
                root.link[j] = (base + p.start) as u32;
                root.count[j] = p.len as u32;
            }
            Some(nodes) => {
                let off = out.len() as u32;
                root.link[j] = off;
                out.extend(nodes.into_iter().map(|mut nd| {
                    for k in 0..4 {
                        if nd.count[k] == 0 && nd.link[k] != super::node::EMPTY {
                            nd.link[k] += off;
                        }
                    }
                    nd
                }));
            }
        }
    }
    out[0] = root;
    out
}

/// The subtrees of the parts (`None`: the part is a leaf), built in parallel.
type Sub = (usize, Option<Vec<Node4>>);

fn build_parts(
    slices: &mut [(usize, &mut [Prim])],
    base: usize,
    parts: &[Part; 4],
    depth: u32,
) -> Vec<Sub> {
    match slices {
        [] => Vec::new(),
        [(j, s)] => {
            let p = parts[*j];
            let sub = (p.len > LEAF_MAX).then(|| {
                if p.len >= PAR_MIN {
                    build_par(s, base + p.start, p.b, depth)
                } else {
                    let mut v = Vec::with_capacity(p.len / 2 + 1);
                    build_seq(s, base + p.start, p.b, depth, &mut v);
                    v
                }
            });
            vec![(*j, sub)]
        }
        _ => {
            let mid = slices.len() / 2;
            let (l, r) = slices.split_at_mut(mid);
            let (mut a, b) = rayon::join(
                || build_parts(l, base, parts, depth),
                || build_parts(r, base, parts, depth),
            );
            a.extend(b);
            a
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::procedural::Rng;

    /// The deepest stack of a traversal that pushes all of a node's children, leaves below
    /// inner nodes so that every leaf waits while the inner siblings are descended (the worst
    /// order; every traversal of the tree pushes a subset).
    fn deepest_stack(nodes: &[Node4]) -> usize {
        let (mut stack, mut deepest) = (vec![Some(0u32)], 1);
        while let Some(top) = stack.pop() {
            let Some(i) = top else { continue };
            let n = &nodes[i as usize];
            let slots = (0..4).filter(|&j| n.link[j] != super::super::node::EMPTY);
            stack.extend(slots.clone().filter(|&j| n.is_leaf(j)).map(|_| None));
            stack.extend(slots.filter(|&j| !n.is_leaf(j)).map(|j| Some(n.link[j])));
            deepest = deepest.max(stack.len());
        }
        deepest
    }

    /// `stack_need` bounds the stack of every traversal, stays within `STACK`, and is 0 for an
    /// empty tree, on random sets, clustered ones and ones whose centroids coincide (the
    /// median split's deep trees).
    #[test]
    fn stack_need_bounds_every_traversal() {
        assert_eq!(stack_need(&[]), 0);
        let mut rng = Rng::new(3);
        for (n, spread) in [
            (1, 1.0),
            (5, 1.0),
            (300, 1.0),
            (5000, 1.0),
            (3000, 0.0),
            (2000, 1e-6),
        ] {
            let mut prims: Vec<Prim> = (0..n)
                .map(|id| {
                    let c = Vec3A::new(rng.f32(), rng.f32(), rng.f32()) * spread;
                    Prim {
                        b: Aabb::new(c, c + Vec3A::splat(0.01)),
                        id,
                    }
                })
                .collect();
            let nodes = build(&mut prims, 0);
            let need = stack_need(&nodes);
            let deepest = deepest_stack(&nodes);
            assert!(deepest <= need, "{n}: deepest {deepest} > need {need}");
            assert!(need <= STACK, "{n}: need {need} > {STACK}");
        }
    }
}
