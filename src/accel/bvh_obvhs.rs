//! The BVH baseline: the `obvhs` crate's PLOC builder (Meister & Bittner 2018, "Parallel
//! Locally-Ordered Clustering for Bounding Volume Hierarchy Construction": Morton-sorted clusters
//! merged with their nearest neighbour under the surface-area distance `d(C_i, C_j) =
//! A(C_i ∪ C_j)` within a search radius) and its CWBVH conversion (Ylitie et al. 2017, eight-wide
//! compressed nodes), traversed by obvhs's own ray traversal with our watertight
//! [`intersect_f32`](crate::geom::watertight::intersect_f32) as the primitive callback.
//!
//! Three per-frame policies ([`ObvhsMode`]): rebuild a Bvh2 with obvhs's fastest preset, refit the
//! frame-0 Bvh2 topology (`refit_all` after resetting the leaf boxes), or rebuild a CWBVH.
//!
//! Exactness. obvhs's slab tests are plain f32 (no rounding allowance) and obvhs clamps tiny
//! direction components to `±1/ε`. So that its culling stays conservative for our exact kernel:
//! leaf boxes are grown by [`BOX_PAD_REL`] of the scene's coordinate scale, the inverse direction is
//! ours (`1/d`, with zero components replaced by `±1e30` so that obvhs's `0·∞` never makes a NaN),
//! and the callback reports `next_up(t)` as the ray's new far distance, so a triangle at exactly the
//! same `t` (a shared edge) is still visited and the tie rule ([`Hit::closer_than`]) decides.
//! obvhs 0.4's `parallel` feature is off: on 2 cores it slowed rebuilds under 100K triangles.

use super::{Accel, Counters, UpdateStats};
use crate::error::Result;
use crate::geom::is_degenerate;
use crate::geom::kernel::{TriKernel, Watertight};
use crate::math::{Hit, Ray};
use crate::scene::hit_filter::accept_hit;
use crate::scene::Frame;
use glam::Vec3A;
use obvhs::aabb::Aabb as OAabb;
use obvhs::bvh2::leaf_collapser::collapse;
use obvhs::bvh2::Bvh2;
use obvhs::cwbvh::bvh2_to_cwbvh::bvh2_to_cwbvh;
use obvhs::cwbvh::CwBvh;
use obvhs::ploc::PlocBuilder;
use obvhs::ray::{Ray as ORay, RayHit};
use obvhs::BvhBuildParams;
use std::marker::PhantomData;

/// Leaf boxes are grown by this fraction of the scene's largest absolute coordinate (plus one), a
/// few hundred ulps: more than the rounding of obvhs's f32 slab test for origins within the scene's
/// scale.
pub(crate) const BOX_PAD_REL: f32 = 64.0 * f32::EPSILON;

/// How the obvhs baseline follows the animation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum ObvhsMode {
    /// Bvh2 rebuilt every frame with `BvhBuildParams::fastest_build()`.
    Rebuild,
    /// Bvh2 built on the first frame, then refitted (`refit_all`) with the same topology.
    Refit,
    /// CWBVH (8-wide compressed) rebuilt every frame from a fastest-preset Bvh2.
    Cwbvh,
}

impl ObvhsMode {
    /// Short name used in reports.
    pub fn name(self) -> &'static str {
        match self {
            ObvhsMode::Rebuild => "obvhs-rebuild",
            ObvhsMode::Refit => "obvhs-refit",
            ObvhsMode::Cwbvh => "obvhs-cwbvh",
        }
    }
}

/// The obvhs BVH baseline (see the module docs), testing triangles with kernel `K` (the exact
/// [`Watertight`] by default; [`crate::geom::kernel::MollerTrumbore`] is a measured knob).
pub struct ObvhsBvh<K: TriKernel = Watertight> {
    mode: ObvhsMode,
    params: BvhBuildParams,
    builder: PlocBuilder,
    boxes: Vec<OAabb>,
    /// Per triangle of the current frame: degenerate ([`is_degenerate`]), never hit.
    degenerate: Vec<bool>,
    bvh2: Bvh2,
    cwbvh: Option<CwBvh>,
    /// Triangle count and connectivity the refit topology was built for.
    built_for: Option<(usize, usize)>,
    _kernel: PhantomData<K>,
}

impl ObvhsBvh {
    /// An empty structure following `mode`, with the exact kernel; call [`Accel::update`].
    pub fn new(mode: ObvhsMode) -> Self {
        Self::with_kernel(mode)
    }
}

impl<K: TriKernel> ObvhsBvh<K> {
    /// An empty structure following `mode`, testing triangles with kernel `K`.
    pub fn with_kernel(mode: ObvhsMode) -> Self {
        Self {
            mode,
            params: BvhBuildParams::fastest_build(),
            builder: PlocBuilder::new(),
            boxes: Vec::new(),
            degenerate: Vec::new(),
            bvh2: Bvh2::default(),
            cwbvh: None,
            built_for: None,
            _kernel: PhantomData,
        }
    }

    /// The policy.
    pub fn mode(&self) -> ObvhsMode {
        self.mode
    }

    /// Recomputes the padded per-triangle boxes into `self.boxes`.
    fn compute_boxes(&mut self, frame: &Frame) {
        let b = frame.bounds();
        let scale = if b.is_finite() {
            b.min.abs().max(b.max.abs()).max_element()
        } else {
            0.0
        };
        let pad = Vec3A::splat(BOX_PAD_REL * (scale + 1.0));
        let fallback = if b.is_finite() && b.is_valid() {
            b.center()
        } else {
            Vec3A::ZERO
        };
        self.boxes.clear();
        self.degenerate.clear();
        for i in 0..frame.len() as u32 {
            let [a, b, c] = frame.tri(i);
            let degenerate = is_degenerate(a, b, c);
            self.degenerate.push(degenerate);
            self.boxes.push(match frame.tri_bounds(i) {
                Some(tb) if !degenerate => OAabb::new(tb.min - pad, tb.max + pad),
                // A degenerate triangle (or one with a non-finite vertex) is never hit; a point
                // box keeps the builder's Morton codes finite, and the callback skips it.
                _ => OAabb::new(fallback, fallback),
            });
        }
    }

    fn rebuild_bvh2(&mut self) {
        let indices: Vec<u32> = (0..self.boxes.len() as u32).collect();
        self.builder.build_with_bvh(
            &mut self.bvh2,
            self.params.ploc_search_distance,
            &self.boxes,
            indices,
            self.params.sort_precision,
            self.params.search_depth_threshold,
        );
        collapse(
            &mut self.bvh2,
            self.params.max_prims_per_leaf.clamp(1, 255),
            self.params.collapse_traversal_cost,
        );
    }

    fn refit(&mut self) {
        let bvh = &mut self.bvh2;
        for node in bvh.nodes.iter_mut() {
            if node.is_leaf() {
                let first = node.first_index as usize;
                let mut bb = OAabb::empty();
                for &p in &bvh.primitive_indices[first..first + node.prim_count as usize] {
                    bb = bb.union(&self.boxes[p as usize]);
                }
                node.set_aabb(bb);
            }
        }
        bvh.refit_all();
    }

    fn stats(&self) -> UpdateStats {
        match (&self.mode, &self.cwbvh) {
            // The CWBVH is converted from the Bvh2, which stays held beside it.
            (ObvhsMode::Cwbvh, Some(c)) => UpdateStats {
                memory_bytes: c.nodes.len() * c.nodes.first().map_or(0, std::mem::size_of_val)
                    + c.primitive_indices.len() * 4
                    + self.bvh2.nodes.len() * std::mem::size_of::<obvhs::bvh2::node::Bvh2Node>()
                    + self.bvh2.primitive_indices.len() * 4,
                nodes: c.nodes.len(),
                refs: c.primitive_indices.len(),
            },
            _ => UpdateStats {
                memory_bytes: self.bvh2.nodes.len()
                    * std::mem::size_of::<obvhs::bvh2::node::Bvh2Node>()
                    + self.bvh2.primitive_indices.len() * 4,
                nodes: self.bvh2.nodes.len(),
                refs: self.bvh2.primitive_indices.len(),
            },
        }
    }
}

/// Bytes an obvhs build over `n` triangles holds at its peak, checked against the memory budget
/// before anything is allocated: the padded boxes (24 bytes) and flags, the PLOC builder's
/// working set (its cluster nodes and Morton codes, bounded here by three copies of the tree's
/// nodes), and the tree (`2n − 1` [`obvhs::bvh2::node::Bvh2Node`]s and `n` indices); CWBVH adds
/// its converted copy (80-byte nodes, at most one per triangle, and the indices).
/// `tests/budget.rs` checks the measured `memory_bytes` against it.
pub(crate) fn estimate_bytes(n: usize, mode: ObvhsMode) -> u64 {
    let n = n as u64;
    let node = std::mem::size_of::<obvhs::bvh2::node::Bvh2Node>() as u64;
    let tree = 2 * n * node + 4 * n;
    let cw = if mode == ObvhsMode::Cwbvh { n * 84 } else { 0 };
    n * (std::mem::size_of::<OAabb>() as u64 + 1) + 3 * 2 * n * node + tree + cw
}

/// `f32::next_up` for the finite non-negative distances the kernel returns (MSRV 1.85 lacks it).
#[inline]
fn next_up(t: f32) -> f32 {
    if t.is_finite() {
        if t == 0.0 {
            f32::from_bits(1)
        } else if t > 0.0 {
            f32::from_bits(t.to_bits() + 1)
        } else {
            f32::from_bits(t.to_bits() - 1)
        }
    } else {
        t
    }
}

/// Our ray in obvhs's form, with a conservative inverse direction (see the module docs).
#[inline]
fn to_obvhs(ray: &Ray) -> ORay {
    let inv = |d: f32| {
        if d.abs() < 1e-30 {
            1e30f32.copysign(d)
        } else {
            1.0 / d
        }
    };
    ORay {
        origin: ray.origin,
        direction: ray.dir,
        inv_direction: Vec3A::new(inv(ray.dir.x), inv(ray.dir.y), inv(ray.dir.z)),
        tmin: ray.t_min,
        tmax: ray.t_max,
    }
}

impl<K: TriKernel> Accel for ObvhsBvh<K> {
    type Scratch = Counters;

    fn name(&self) -> String {
        match (self.mode, K::SUFFIX) {
            (m, "") => m.name().into(),
            // The rebuilt tree is the one other kernels are measured on (`obvhs-mt`).
            (ObvhsMode::Rebuild, k) => format!("obvhs{k}"),
            (m, k) => format!("{}{k}", m.name()),
        }
    }

    fn update(&mut self, frame: &Frame) -> Result<UpdateStats> {
        let n = frame.len();
        crate::budget::check(
            || format!("the obvhs BVH of {n} triangles"),
            estimate_bytes(n, self.mode),
        )?;
        self.compute_boxes(frame);
        let key = (frame.len(), frame.triangles().as_ptr() as usize);
        match self.mode {
            ObvhsMode::Rebuild => self.rebuild_bvh2(),
            ObvhsMode::Refit => {
                if self.built_for == Some(key) && !self.bvh2.nodes.is_empty() {
                    self.refit();
                } else {
                    self.rebuild_bvh2();
                    self.built_for = Some(key);
                }
            }
            ObvhsMode::Cwbvh => {
                self.rebuild_bvh2();
                self.cwbvh = if self.bvh2.nodes.is_empty() {
                    None
                } else {
                    Some(bvh2_to_cwbvh(
                        &self.bvh2,
                        self.params.max_prims_per_leaf.clamp(1, 3),
                        true,
                        false,
                    ))
                };
            }
        }
        Ok(self.stats())
    }

    fn intersect(&self, frame: &Frame, ray: &Ray, s: &mut Counters) -> Option<Hit> {
        if !ray.is_valid() || frame.is_empty() || ray.t_min > ray.t_max {
            return None;
        }
        crate::count!(s, rays += 1);
        let mut pre = K::pre(ray);
        let mut best: Option<Hit> = None;
        let oray = to_obvhs(ray);
        let mut tests = 0u64;
        let mut callback = |indices: &[u32], slot: usize| -> f32 {
            let Some(&tri) = indices.get(slot) else {
                return f32::INFINITY;
            };
            if self.degenerate.get(tri as usize).is_none_or(|&d| d) {
                return f32::INFINITY;
            }
            tests += 1;
            let [a, b, c] = frame.tri(tri);
            let h = K::intersect(&pre, a, b, c);
            if let Some(h) = h.filter(|_| accept_hit(frame, tri, [a, b, c], ray.origin, ray.dir)) {
                let hit = h.hit(tri, frame.mesh_of(tri));
                if best.is_none_or(|b| hit.closer_than(&b)) {
                    best = Some(hit);
                    K::set_t_max(&mut pre, h.t);
                    return next_up(h.t);
                }
            }
            f32::INFINITY
        };
        let mut rh = RayHit::none();
        match (&self.mode, &self.cwbvh) {
            (ObvhsMode::Cwbvh, Some(c)) => {
                let idx = &c.primitive_indices;
                c.ray_traverse(oray, &mut rh, |_, slot| callback(idx, slot));
            }
            (ObvhsMode::Cwbvh, None) => {}
            _ => {
                let idx = &self.bvh2.primitive_indices;
                self.bvh2
                    .ray_traverse(oray, &mut rh, |_, slot| callback(idx, slot));
            }
        }
        crate::count!(s, tri_tests += tests);
        let _ = tests;
        best
    }
}
