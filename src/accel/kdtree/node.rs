//! kd-tree node layout (the OpenRT / Wald-thesis layout, docs/algorithms.md §3.1): 8 bytes per node,
//! `{ word: u32, flags: u32 }`. `flags & 3` is the split axis (0, 1, 2) or 3 for a leaf;
//! `flags >> 2` is the index of the first of two adjacent children (inner node) or the number of
//! references (leaf). `word` holds the split position's bits (inner) or the index of the leaf's
//! first entry in the reference array (leaf).

use crate::math::Aabb;

/// One kd-tree node (inner or leaf), 8 bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[repr(C)]
pub struct KdNode {
    word: u32,
    flags: u32,
}

const _: () = assert!(std::mem::size_of::<KdNode>() == 8);

/// Largest child index or leaf count a node can encode (30 bits).
pub(crate) const MAX_NODE_FIELD: u32 = (1 << 30) - 1;

impl KdNode {
    /// An inner node splitting `axis` at `split`; children at `child` and `child + 1`.
    #[inline]
    pub fn inner(axis: usize, split: f32, child: u32) -> Self {
        debug_assert!(axis < 3 && child <= MAX_NODE_FIELD);
        Self {
            word: split.to_bits(),
            flags: (child << 2) | axis as u32,
        }
    }

    /// A leaf referencing `count` entries of the reference array from `first`.
    #[inline]
    pub fn leaf(first: u32, count: u32) -> Self {
        debug_assert!(count <= MAX_NODE_FIELD);
        Self {
            word: first,
            flags: (count << 2) | 3,
        }
    }

    /// True for a leaf.
    #[inline]
    pub fn is_leaf(&self) -> bool {
        self.flags & 3 == 3
    }

    /// Split axis of an inner node (3 for a leaf).
    #[inline]
    pub fn axis(&self) -> usize {
        (self.flags & 3) as usize
    }

    /// Split position of an inner node.
    #[inline]
    pub fn split(&self) -> f32 {
        f32::from_bits(self.word)
    }

    /// Index of the first child (the one below the split); the second is `+ 1`.
    #[inline]
    pub fn child(&self) -> u32 {
        self.flags >> 2
    }

    /// First reference of a leaf.
    #[inline]
    pub fn first(&self) -> u32 {
        self.word
    }

    /// Number of references of a leaf.
    #[inline]
    pub fn count(&self) -> u32 {
        self.flags >> 2
    }

    /// The same node with child / reference indices shifted (used when subtrees built in
    /// parallel are appended to the main arrays).
    #[inline]
    #[cfg(feature = "parallel")]
    pub(super) fn relocated(self, node_base: u32, ref_base: u32) -> Self {
        if self.is_leaf() {
            Self {
                word: self.word + ref_base,
                ..self
            }
        } else {
            Self {
                flags: self.flags + (node_base << 2),
                ..self
            }
        }
    }
}

/// The two child boxes of `voxel` cut at `split` on `axis` (below, above).
#[inline]
pub(crate) fn split_voxel(voxel: &Aabb, axis: usize, split: f32) -> (Aabb, Aabb) {
    let mut l = *voxel;
    let mut r = *voxel;
    l.max[axis] = split;
    r.min[axis] = split;
    (l, r)
}

/// A built kd-tree: nodes (root at 0), the leaf reference array (primitive indices) and the
/// root box, nothing else (the builder's scratch is its own type,
/// [`KdBuildScratch`](crate::KdBuildScratch)). Built by [`KdTree::rebuild`]; traversed by the
/// methods in `traverse.rs` and `frustum.rs`. Its buffers are reused across rebuilds.
#[derive(Clone, Debug, Default)]
pub struct KdTree {
    pub(super) nodes: Vec<KdNode>,
    pub(super) refs: Vec<u32>,
    pub(super) bounds: Aabb,
    pub(super) depth: u32,
}

impl KdTree {
    /// An empty tree (no nodes until [`KdTree::rebuild`]).
    pub fn new() -> Self {
        Self::default()
    }
    /// The nodes; the root is `nodes()[0]` (empty slice before the first build).
    pub fn nodes(&self) -> &[KdNode] {
        &self.nodes
    }
    /// The reference array that leaves index into (primitive indices).
    pub fn refs(&self) -> &[u32] {
        &self.refs
    }
    /// The primitive indices of a leaf.
    #[inline]
    pub fn leaf_refs(&self, leaf: &KdNode) -> &[u32] {
        let f = leaf.first() as usize;
        self.refs.get(f..f + leaf.count() as usize).unwrap_or(&[])
    }
    /// The root box (union of the primitives' bounds; [`Aabb::EMPTY`] for an empty tree).
    pub fn bounds(&self) -> Aabb {
        self.bounds
    }
    /// Depth of the deepest leaf (root = 0).
    pub fn depth(&self) -> u32 {
        self.depth
    }
    /// An empty tree whose next build reuses the allocations of `nodes` and `refs`.
    pub(crate) fn with_buffers(nodes: Vec<KdNode>, refs: Vec<u32>) -> Self {
        Self {
            nodes,
            refs,
            ..Self::default()
        }
    }
    /// The nodes, the reference array and the root box, for a structure that keeps them.
    pub(crate) fn into_parts(self) -> (Vec<KdNode>, Vec<u32>, Aabb) {
        (self.nodes, self.refs, self.bounds)
    }
    /// Bytes held by nodes and references.
    pub fn memory_bytes(&self) -> usize {
        self.nodes.capacity() * std::mem::size_of::<KdNode>()
            + self.refs.capacity() * std::mem::size_of::<u32>()
    }
}
