//! SAH kd-tree rebuilt per frame (Wald & Havran 2006 O(N log N) build with perfect splits),
//! traversed by single rays, 4-ray packets (Wald's "OR" packet traversal) or frusta with
//! inverse frustum culling and adaptive frustum splitting (Reshetov et al. 2005, MLRTA).
//!
//! * `node.rs`: 8-byte nodes and the [`KdTree`] arrays;
//! * `build.rs`: the builder, generic over [`KdPrimitives`] (triangles or boxes) — see the
//!   governing SAH formula there — and its scratch, [`KdBuildScratch`], kept by whoever
//!   rebuilds;
//! * `validate.rs`: [`KdTree::validate`];
//! * `traverse.rs`: single-ray and 4-ray packet traversal;
//! * `packet.rs`: 16-ray wide packet traversal (shared stack, per-packet decisions, wide leaf
//!   tests);
//! * `frustum.rs`: frustum traversal of common-origin tiles.
//!
//! [`KdTreeAccel`] wraps it as an [`Accel`]; its [`KdMode`] chooses what `intersect4` and
//! `trace_tile` use.

mod build;
mod frustum;
mod node;
mod packet;
mod traverse;
mod validate;

pub(crate) use build::estimate_bytes;
pub use build::{
    BoxPrims, KdBuildScratch, KdBuildStats, KdParams, KdPrimitives, TriangleBoxPrims, TrianglePrims,
};
pub(crate) use frustum::Beam;
pub use node::KdTree;
pub(crate) use node::{split_voxel, KdNode};

use super::{Accel, Counters, Hit4, TileRays, UpdateStats};
use crate::error::Result;
use crate::math::{Hit, Ray};
use crate::scene::Frame;
use crate::simd::Ray4;

/// How a [`KdTreeAccel`] traces packets and tiles.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum KdMode {
    /// Every ray on its own (`intersect4` and `trace_tile` loop over single rays).
    #[default]
    Single,
    /// Packets: `trace_tile` as 16-ray (4×4) wide packets from the root, `intersect4` as 4-ray
    /// packets.
    Packet,
    /// `trace_tile` by frustum traversal with adaptive splitting; `intersect4` by packets.
    Frustum,
    /// Inexact knob: [`KdMode::Frustum`] with each block's frustum bounded by its corner rays
    /// only (exact on camera tiles, not on scattered directions such as shadow rays).
    FrustumCorners,
}

/// A kd-tree over the frame's triangles, rebuilt in every [`Accel::update`].
#[derive(Debug, Default)]
pub struct KdTreeAccel {
    /// The tree of the last update.
    pub tree: KdTree,
    /// Build parameters.
    pub params: KdParams,
    /// How tiles are traced.
    pub mode: KdMode,
    /// Clip triangles to voxels (perfect splits); `false` clips their boxes only.
    pub box_clipping: bool,
    /// The builder's scratch, kept to reuse its allocations from frame to frame.
    pub scratch: KdBuildScratch,
}

impl KdTreeAccel {
    /// An empty structure tracing in `mode`, rebuilt per frame with [`KdParams::fast`] (the
    /// Wald–Havran constants with a shallower depth limit) and perfect splits.
    pub fn new(mode: KdMode) -> Self {
        Self {
            mode,
            params: KdParams::fast(),
            ..Self::default()
        }
    }
}

impl Accel for KdTreeAccel {
    type Scratch = Counters;

    fn name(&self) -> String {
        match self.mode {
            KdMode::Single => "kdtree".into(),
            KdMode::Packet => "kdtree-packet".into(),
            KdMode::Frustum => "kdtree-frustum".into(),
            KdMode::FrustumCorners => "kdtree-frustum-corners".into(),
        }
    }

    fn update(&mut self, frame: &Frame) -> Result<UpdateStats> {
        let st = if self.box_clipping {
            let prims = TriangleBoxPrims(frame);
            self.tree
                .rebuild_with(&prims, &self.params, &mut self.scratch)?
        } else {
            let prims = TrianglePrims(frame);
            self.tree
                .rebuild_with(&prims, &self.params, &mut self.scratch)?
        };
        Ok(UpdateStats {
            memory_bytes: self.tree.memory_bytes() + self.scratch.memory_bytes(),
            nodes: st.nodes,
            refs: st.refs,
        })
    }

    fn intersect(&self, frame: &Frame, ray: &Ray, s: &mut Counters) -> Option<Hit> {
        self.tree.intersect(frame, ray, s)
    }

    fn intersect4(&self, frame: &Frame, rays: &Ray4, s: &mut Counters) -> Hit4 {
        match self.mode {
            KdMode::Single => std::array::from_fn(|i| {
                if rays.is_active(i) {
                    self.tree.intersect(frame, &rays.lane(i), s)
                } else {
                    None
                }
            }),
            KdMode::Packet | KdMode::Frustum | KdMode::FrustumCorners => {
                self.tree.intersect4(frame, rays, s)
            }
        }
    }

    fn trace_tile(
        &self,
        frame: &Frame,
        tile: &TileRays,
        out: &mut [Option<Hit>],
        s: &mut Counters,
    ) {
        match self.mode {
            KdMode::Single => {
                for (i, o) in out.iter_mut().enumerate().take(tile.dirs.len()) {
                    *o = self.tree.intersect(frame, &tile.ray(i), s);
                }
            }
            KdMode::Packet => self.trace_tile_packets(frame, tile, out, s),
            KdMode::Frustum => self.tree.trace_tile_frustum(frame, tile, out, s),
            KdMode::FrustumCorners => self.tree.trace_tile_frustum_corners(frame, tile, out, s),
        }
    }
}

impl KdTreeAccel {
    /// A tile as 4×4-ray wide packets from the root (its incomplete last row ray by ray).
    fn trace_tile_packets(
        &self,
        frame: &Frame,
        tile: &TileRays,
        out: &mut [Option<Hit>],
        s: &mut Counters,
    ) {
        let n = tile.dirs.len().min(out.len());
        let w = tile.width;
        if w == 0 || self.tree.nodes.is_empty() {
            out[..n].fill(None);
            return;
        }
        let h = (n / w as usize) as u32;
        let bounds = self.tree.bounds;
        let mut stack = Vec::with_capacity(traverse::STACK);
        for y in (0..h).step_by(4) {
            for x in (0..w).step_by(4) {
                let rect = (x, y, 4.min(w - x), 4.min(h - y));
                for yy in y..y + rect.3 {
                    let r = (yy * w + x) as usize;
                    out[r..r + rect.2 as usize].fill(None);
                }
                self.tree
                    .trace_block(frame, tile, rect, (0, &bounds), out, &mut stack, s);
            }
        }
        for (i, o) in out.iter_mut().enumerate().take(n).skip((w * h) as usize) {
            *o = self.tree.intersect(frame, &tile.ray(i), s);
        }
    }
}
