//! A dynamic 4-wide BVH of our own: binned-SAH build, per-frame refit with a rebuild once the
//! refitted tree's SAH cost has grown past a measured threshold, and traversal of single rays
//! and of whole tiles as large coherent packets with interval-arithmetic frustum culling and
//! first-active-ray tracking (Wald, Boulos, Shirley, "Ray Tracing Deformable Scenes Using
//! Dynamic Bounding Volume Hierarchies", ACM TOG 26(1), 2007; docs/bvh.md).
//!
//! * `node.rs`: `Node4`, four child boxes in SoA, and the 4-wide slab test with
//!   its scalar twin;
//! * `build.rs`: binned-SAH build into 4-wide nodes, parallel for large subtrees;
//! * `refit.rs`: bottom-up refit, the leaf-ordered vertex copy and the SAH cost;
//! * `traverse.rs`: single-ray closest-hit and any-hit traversal;
//! * `frustum.rs`: the packet's interval bounds and the 4-child frustum cull (with its scalar
//!   twin);
//! * `packet.rs`: `trace_tile` as large packets of 16-ray chunks;
//! * `placed.rs`: single rays through a tree built in object space and placed by a transform
//!   (rigid instances), leaves tested in world space;
//! * `placed_packet.rs`: the same for packets of 16-ray chunks, on `packet.rs`'s traversal.
//!
//! [`Bvh`] can be built over all of a frame's triangles or over a given list of triangle ids
//! (a bottom level of a two-level scene); [`BvhAccel`] wraps it as an [`Accel`].

mod build;
mod frustum;
mod node;
mod packet;
mod placed;
mod placed_packet;
mod refit;
mod traverse;

pub(crate) use placed::{placed_stack, PlacedRay, PlacedStack};
pub(crate) use placed_packet::{packet_rects, BoxGroups, PlacedOrigin, TilePacket};

use super::{Accel, Counters, TileRays, UpdateStats};
use crate::error::Result;
use crate::math::{Hit, Ray};
use crate::scene::Frame;
use build::Prim;
use glam::Vec3A;
use node::Node4;

/// Refitted SAH cost over the cost at the last build past which [`BvhAccel`] rebuilds (measured
/// over long clips: docs/bvh.md).
pub(crate) const DEFAULT_REBUILD_RATIO: f32 = 1.5;

/// A 4-wide BVH over a set of a frame's triangles.
#[derive(Debug, Default)]
pub struct Bvh {
    nodes: Vec<Node4>,
    /// Triangle ids in leaf order.
    ids: Vec<u32>,
    /// The triangles' vertices in leaf order (refreshed by every refit).
    verts: Vec<[Vec3A; 3]>,
    /// Triangles of the set left out at the build (a non-finite vertex).
    excluded: Vec<u32>,
    /// The set the tree was built over (`None`: every triangle of the frame).
    subset: Option<Vec<u32>>,
    /// Triangles of the frame at the build.
    frame_len: usize,
    prims: Vec<Prim>,
    cost: f32,
    cost_built: f32,
    /// The frame last refitted to (whole-frame trees).
    stamp: refit::FrameStamp,
    /// Entries the traversal stacks need for this tree ([`build::stack_need`]).
    stack_need: usize,
}

impl Bvh {
    /// Builds over every triangle of `frame`.
    pub fn build(&mut self, frame: &Frame) {
        self.subset = None;
        self.rebuild(frame);
    }

    /// Builds over the triangles `ids` of `frame` (ids out of range are ignored).
    pub fn build_subset(&mut self, frame: &Frame, ids: &[u32]) {
        self.subset = Some(ids.to_vec());
        self.rebuild(frame);
    }

    /// Rebuilds over the same set as the last build.
    pub fn rebuild(&mut self, frame: &Frame) {
        let mut prims = std::mem::take(&mut self.prims);
        prims.clear();
        self.excluded.clear();
        let n = frame.len() as u32;
        self.frame_len = frame.len();
        let all: Box<dyn Iterator<Item = u32>> = match &self.subset {
            Some(s) => Box::new(s.iter().copied().filter(|&i| i < n)),
            None => Box::new(0..n),
        };
        for id in all {
            match frame.tri_bounds(id) {
                Some(b) => prims.push(Prim { b, id }),
                None => self.excluded.push(id),
            }
        }
        self.nodes = build::build(&mut prims, 0);
        self.stack_need = build::stack_need(&self.nodes);
        self.ids.clear();
        self.ids.extend(prims.iter().map(|p| p.id));
        self.prims = prims;
        // Boxes of the build are those of the prims; the refit gives the leaf vertex copy.
        let ok = self.refit_boxes(frame);
        debug_assert!(ok, "a fresh build refits");
        self.cost_built = self.cost;
    }

    /// Refits the tree to `frame`. Returns `false` when it cannot be refitted (the frame has a
    /// different triangle count, or a triangle's finiteness changed): rebuild then.
    pub fn refit(&mut self, frame: &Frame) -> bool {
        frame.len() == self.frame_len && (self.refitted_to(frame) || self.refit_boxes(frame))
    }

    /// Refits, or rebuilds when refitting is impossible or the SAH cost has grown past
    /// `ratio` × the cost at the last build. Returns true when it rebuilt.
    pub fn update(&mut self, frame: &Frame, ratio: f32) -> bool {
        if self.nodes.is_empty() && self.excluded.is_empty() && self.frame_len == 0 {
            self.rebuild(frame);
            return true;
        }
        if !self.refit(frame) || self.cost > self.cost_built * ratio {
            self.rebuild(frame);
            return true;
        }
        false
    }

    /// The SAH cost of the tree as last refitted (relative to the root's area).
    pub fn sah_cost(&self) -> f32 {
        self.cost
    }

    /// The SAH cost at the last build.
    pub fn built_cost(&self) -> f32 {
        self.cost_built
    }

    /// Nodes (4-wide).
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// Triangles in the tree.
    pub fn tri_count(&self) -> usize {
        self.ids.len()
    }

    /// Bytes held.
    pub fn memory_bytes(&self) -> usize {
        self.nodes.capacity() * std::mem::size_of::<Node4>()
            + self.ids.capacity() * 4
            + self.verts.capacity() * std::mem::size_of::<[Vec3A; 3]>()
            + self.prims.capacity() * std::mem::size_of::<Prim>()
            + self.stamp.memory_bytes()
    }

    /// Checks the tree's invariants against `frame`: every child box holds its subtree's
    /// triangles, every triangle of the set is in one leaf or excluded. `Err` names the first
    /// violation.
    pub fn validate(&self, frame: &Frame) -> std::result::Result<(), String> {
        let mut seen = vec![false; frame.len()];
        for (k, &id) in self.ids.iter().enumerate() {
            let s = seen
                .get_mut(id as usize)
                .ok_or_else(|| format!("leaf ref {k}: triangle {id} out of range"))?;
            if *s {
                return Err(format!("triangle {id} in two leaves"));
            }
            *s = true;
        }
        for (i, n) in self.nodes.iter().enumerate() {
            for j in 0..4 {
                if n.link[j] == node::EMPTY {
                    continue;
                }
                let b = n.child_box(j);
                let inside = |p: Vec3A| b.contains(p);
                if n.is_leaf(j) {
                    let r = n.link[j] as usize..(n.link[j] + n.count[j]) as usize;
                    for k in r {
                        let t = frame.tri(self.ids[k]);
                        if !t.iter().all(|&p| inside(p)) {
                            return Err(format!("node {i} child {j}: triangle outside"));
                        }
                    }
                } else {
                    let c = n.link[j] as usize;
                    if c <= i || c >= self.nodes.len() {
                        return Err(format!("node {i} child {j}: bad link {c}"));
                    }
                    let cb = self.nodes[c].bounds();
                    if !b.contains_box(&cb) {
                        return Err(format!("node {i} child {j}: child box outside"));
                    }
                }
            }
        }
        let set: Vec<u32> = match &self.subset {
            Some(s) => s.clone(),
            None => (0..frame.len() as u32).collect(),
        };
        for id in set {
            if (id as usize) < frame.len() && !seen[id as usize] && !self.excluded.contains(&id) {
                return Err(format!("triangle {id} missing"));
            }
        }
        Ok(())
    }
}

/// How a [`BvhAccel`] updates per frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum BvhMode {
    /// Refit every frame; rebuild when the SAH cost grew past the threshold.
    #[default]
    Refit,
    /// Rebuild every frame.
    Rebuild,
}

/// The [`Bvh`] over a whole frame as an [`Accel`]: single rays, 4-ray packets (lane by lane),
/// and tiles as large packets.
#[derive(Debug)]
pub struct BvhAccel {
    /// The tree, refitted or rebuilt by [`Accel::update`].
    pub bvh: Bvh,
    /// When to rebuild rather than refit.
    pub mode: BvhMode,
    /// See `DEFAULT_REBUILD_RATIO`.
    pub rebuild_ratio: f32,
    /// Rebuilds done by [`Accel::update`] (the first build included).
    pub rebuilds: u32,
}

impl BvhAccel {
    /// An empty structure updating in `mode`.
    pub fn new(mode: BvhMode) -> Self {
        Self {
            bvh: Bvh::default(),
            mode,
            rebuild_ratio: DEFAULT_REBUILD_RATIO,
            rebuilds: 0,
        }
    }
}

impl Accel for BvhAccel {
    type Scratch = Counters;

    fn name(&self) -> String {
        match self.mode {
            BvhMode::Refit => "bvh".into(),
            BvhMode::Rebuild => "bvh-rebuild".into(),
        }
    }

    fn update(&mut self, frame: &Frame) -> Result<UpdateStats> {
        let rebuilt = match self.mode {
            BvhMode::Rebuild => {
                self.bvh.build(frame);
                true
            }
            BvhMode::Refit => self.bvh.update(frame, self.rebuild_ratio),
        };
        self.rebuilds += rebuilt as u32;
        Ok(UpdateStats {
            memory_bytes: self.bvh.memory_bytes(),
            nodes: self.bvh.node_count(),
            refs: self.bvh.tri_count(),
        })
    }

    fn intersect(&self, frame: &Frame, ray: &Ray, s: &mut Counters) -> Option<Hit> {
        self.bvh.intersect(frame, ray, s)
    }

    fn occluded(&self, frame: &Frame, ray: &Ray, s: &mut Counters) -> bool {
        self.bvh.occluded(frame, ray, s)
    }

    fn trace_tile(
        &self,
        frame: &Frame,
        tile: &TileRays,
        out: &mut [Option<Hit>],
        s: &mut Counters,
    ) {
        self.bvh.trace_tile(frame, tile, out, s)
    }
}
