//! Clustered space-time kd-tree by motion decomposition (Günther, Friedrich, Wald, Seidel,
//! Slusallek, "Ray Tracing Animated Scenes using Motion Decomposition", Computer Graphics Forum
//! 25(3), EG 2006).
//!
//! Every vertex of a cluster moves by the cluster's affine map plus a residual,
//! `v(t) = M(t)·v(t₀) + δ(t)`, so in the cluster's rest space `M(t)⁻¹·v(t) = v(t₀) + M(t)⁻¹·δ(t)`
//! moves only by the residual. Built once from the whole [`Scene`] ([`SpaceTimeKd::build`]):
//! 1. sample `F` frames; decompose the motion into clusters with least-squares affine maps per
//!    frame ([`cluster`], [`fit`]);
//! 2. per triangle, the *space-time box* enclosing its rest-space positions over all sampled
//!    frames; one SAH kd-tree per cluster over these boxes ([`build`]).
//!
//! Per frame ([`Accel::update`]): the clusters' transforms at the frame's time (exact at a sampled
//! time, blended between the two nearest samples otherwise), their world boxes (8 transformed
//! corners) — nothing else. Rays are traced by [`traverse`] with the final triangle test in world
//! space.
//!
//! **Between sampled frames** (a time `t = (1 − s)·t_k + s·t_{k+1}`, `0 < s < 1`) the cluster's
//! map is the entry-wise blend `M(s) = (1 − s)·M_k + s·M_{k+1}` and the world box is the union of
//! the two sampled frames' world boxes. When the animation moves every vertex on a straight line
//! between consecutive sampled times ([`Animation::linear_keys`](crate::scene::Animation): a
//! keyframed animation sampled at its keys, which [`SpaceTimeKd::build`] does with
//! `sampled_frames = 0`), **the bounds hold at every `t`**, with a per-cluster widening `ε(t)`
//! of the fat ray:
//!
//! * a vertex is `v(s) = (1 − s)·v_k + s·v_{k+1}` with `v_j = M_j·p_j`, `p_j` its rest-space
//!   positions at the keys, both in its triangle's box `B`. Since `M(s)·p = (1 − s)·M_k·p +
//!   s·M_{k+1}·p` for every `p`, `M(s)⁻¹·v(s) = p(s) + s·(A − I)·(p_{k+1} − p_k)` with
//!   `p(s) = (1 − s)·p_k + s·p_{k+1} ∈ B` (a box is convex) and `A = L(s)⁻¹·L_{k+1}` (linear
//!   parts). So every vertex, and every point of the triangle (an affine map keeps convex
//!   combinations), lies within `ε = s·‖A − I‖∞·E` of `B` in the ∞-norm, `E` the largest box
//!   extent of the cluster;
//! * the world point is on the segment `[v_k, v_{k+1}]`, inside the union of the two key world
//!   boxes, so the top level cannot skip the cluster;
//! * the f32 evaluation of the blend and of `s` adds at most `16·2⁻²⁴·W` in world space (`W` the
//!   largest world coordinate of the union box), `‖L(s)⁻¹‖∞` times that in rest space;
//! * when `M(s)` is near singular, the nearer key's map `M_j` is used instead and
//!   `ε = Σ_{f∈{k,k+1}} w_f·(‖L_{G_f} − I‖∞·R + ‖b_{G_f}‖∞)`, `G_f = M_j⁻¹·M_f`, `w_k = 1 − s`,
//!   `w_{k+1} = s`, `R` the largest rest-space coordinate of the cluster's root box.
//!
//! The traversal visits every leaf whose voxel the ray passes within `δ + ε` of, so it reaches
//! a leaf holding the triangle (the argument of the sampled frames, [`traverse`]). A test checks
//! a keyframed scene at in-between times against the reference. For animations that are not
//! linear between samples (the procedural scenes) a triangle can still leave its box between
//! samples: there the number of sampled frames is the knob
//! ([`SpaceTimeParams::sampled_frames`]) and the tests measure the disagreements it leaves.
//!
//! **Time segments** ([`SpaceTimeParams::segment_frames`] `= S`): one structure (decomposition
//! and trees) per run of `S` sampled intervals, consecutive segments sharing their boundary
//! sample; a frame at time `t` uses the last segment starting at or before `t`, whose samples
//! bracket `t`, so every statement above holds per segment (exact at every sampled time, and
//! between keys of linear keyframes). A deforming surface sweeps a short time range only, so
//! segments cut the trace of deforming scenes (measured: docs/experiments.md#spacetime-segments).
//!
//! The default `S = 8` ([`DEFAULT_SEGMENT_FRAMES`]) takes 2–2.5× off wave's and twister's trace
//! for 6–7× the memory (still 1/4–1/6 of 49 per-frame trees) and 3–5× the preprocessing; rigid
//! marbles gains nothing. Shorter segments keep cutting wave's trace (S = 1: 6×) but the memory
//! then exceeds the per-frame trees' and the preprocessing grows by the decomposition of every
//! segment (about 0.35 s each at 16K). No "auto" rule: predicting the trace time per segment
//! length needs the decomposition and trees themselves, i.e. the preprocessing it would save.

//!
//! Where it wins: only at large N and low resolution, where the grid's per-frame rebuild is a large
//! part of its frame (1M triangles at 256²); at 16K–100K and 1024² the grid's frame is 2–4×
//! faster. The measurements: docs/experiments.md#spacetime-measured.

pub(crate) mod build;
pub(crate) mod cluster;
pub(crate) mod fit;
pub(crate) mod packet;
pub(crate) mod traverse;

pub(crate) use build::KdTree;
pub use cluster::ClusterParams;
pub(crate) use cluster::GrowthStep;
pub(crate) use fit::Affine64;

use super::kdtree::KdBuildScratch;
use super::{Accel, Counters, Scratch, TileRays, UpdateStats};
use crate::error::{Error, Result};
use crate::math::{Aabb, Hit, Ray};
use crate::scene::{Frame, Scene};
use crate::simd::F32x4;
use glam::{DMat3, Vec3A};
use std::time::Instant;
use traverse::{ClusterFrame, LocalOrigin};

/// Entries of the per-ray mailbox (recently tested triangles).
pub(crate) const MAILBOX: usize = 16;

/// Default [`SpaceTimeParams::segment_frames`], chosen by measurement (the module docs' segment
/// table): it cuts wave's and twister's trace time 2–2.5× at 1/4 to 1/6 of the memory of
/// 49 per-frame trees; shorter segments trace deforming motion faster still but cost more
/// memory and preprocessing than they save.
pub(crate) const DEFAULT_SEGMENT_FRAMES: usize = 8;

/// Knobs of the space-time kd-tree.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpaceTimeParams {
    /// Frames sampled for the bounds, evenly spread over the scene's time range; `0` samples
    /// the animation's keys when it is linear between them
    /// ([`Animation::linear_keys`](crate::scene::Animation), exact at every time), else every
    /// frame of the scene (`Scene::frame_time(0..frame_count)`, exact at every frame time).
    pub sampled_frames: usize,
    /// The clustering.
    pub cluster: ClusterParams,
    /// Time segments: `S > 0` builds one space-time structure per run of `S` consecutive
    /// sampled intervals (`S + 1` samples, consecutive segments sharing their boundary sample)
    /// and a frame uses the segment holding its time; `0` builds one structure for the whole
    /// animation. Deforming motion (wave) sweeps less per segment; rigid motion gains nothing.
    pub segment_frames: usize,
}

impl Default for SpaceTimeParams {
    fn default() -> Self {
        Self {
            sampled_frames: 0,
            cluster: ClusterParams::default(),
            segment_frames: DEFAULT_SEGMENT_FRAMES,
        }
    }
}

/// What preprocessing did.
#[derive(Clone, Debug, Default)]
pub struct PrepStats {
    /// Seconds spent decomposing the motion.
    pub decompose_s: f64,
    /// Seconds spent computing boxes and building the trees.
    pub build_s: f64,
    /// The growth history of the clustering.
    pub history: Vec<GrowthStep>,
    /// Fits that fell back to translation only.
    pub translation_fallbacks: usize,
}

/// Per-thread state: the kd stacks, the top-level orders, the tile's rest-space origins and
/// cluster candidates, a mailbox and the counters.
#[derive(Clone, Debug)]
pub struct SpaceTimeScratch {
    pub(crate) stack: Vec<(usize, f32, f32)>,
    pub(crate) order: Vec<(f32, u32)>,
    pub(crate) stack4: Vec<(u32, F32x4, F32x4)>,
    pub(crate) order4: Vec<packet::PacketEntry>,
    pub(crate) origins: Vec<Option<LocalOrigin>>,
    pub(crate) cands: Vec<u32>,
    pub(crate) entries: Vec<packet::SubTileEntry>,
    pub(crate) dirs: Vec<Vec3A>,
    pub(crate) mailbox: [u32; MAILBOX],
    pub(crate) mail_next: usize,
    counters: Counters,
}

impl Default for SpaceTimeScratch {
    fn default() -> Self {
        Self {
            stack: Vec::with_capacity(64),
            order: Vec::new(),
            stack4: Vec::with_capacity(64),
            order4: Vec::new(),
            origins: Vec::new(),
            cands: Vec::new(),
            entries: Vec::new(),
            dirs: Vec::new(),
            mailbox: [u32::MAX; MAILBOX],
            mail_next: 0,
            counters: Counters::default(),
        }
    }
}

impl SpaceTimeScratch {
    /// Empties the mailbox (a new ray or packet).
    #[inline]
    pub(crate) fn clear_mailbox(&mut self) {
        self.mailbox = [u32::MAX; MAILBOX];
        self.mail_next = 0;
    }

    /// True when `tri` was tested recently (for this ray or packet); else records it.
    #[inline]
    pub(crate) fn seen(&mut self, tri: u32) -> bool {
        if self.mailbox.contains(&tri) {
            crate::count!(self, mailbox_hits += 1);
            return true;
        }
        self.mailbox[self.mail_next] = tri;
        self.mail_next = (self.mail_next + 1) % MAILBOX;
        false
    }
}

impl Scratch for SpaceTimeScratch {
    fn counters(&self) -> &Counters {
        &self.counters
    }
    fn counters_mut(&mut self) -> &mut Counters {
        &mut self.counters
    }
}

/// The space-time kd-tree: built once for a whole animation (see the module docs).
#[derive(Clone, Debug, Default)]
pub struct SpaceTimeKd {
    /// Sampled times, increasing.
    times: Vec<f32>,
    /// `transforms[c][f]`, `inverses[c][f]` at sampled frame `f`.
    transforms: Vec<Vec<Affine64>>,
    inverses: Vec<Vec<Affine64>>,
    trees: Vec<KdTree>,
    cluster_of: Vec<u32>,
    /// Largest extent (any axis) of a space-time box, per cluster: `E` of the module docs.
    extent: Vec<f64>,
    /// The animation moves linearly between the sampled times (the bounds hold at every time).
    linear: bool,
    triangle_count: usize,
    /// This frame's cluster state.
    current: Vec<ClusterFrame>,
    prep: PrepStats,
    /// Time segments ([`SpaceTimeParams::segment_frames`]), each a whole structure over its
    /// samples; empty when this structure is not segmented.
    segments: Vec<SpaceTimeKd>,
    /// The segment of the current frame.
    active: usize,
}

impl SpaceTimeKd {
    /// Preprocesses `scene`: samples its frames, decomposes the motion, builds the trees.
    pub fn build(scene: &Scene, params: SpaceTimeParams) -> Result<Self> {
        let keys = scene
            .animation()
            .linear_keys()
            .filter(|k| params.sampled_frames == 0 && !k.is_empty());
        let times: Vec<f32> = if let Some(k) = keys {
            k.to_vec()
        } else if params.sampled_frames == 0 {
            (0..scene.frame_count())
                .map(|f| scene.frame_time(f))
                .collect()
        } else {
            let n = params.sampled_frames;
            let (a, b) = scene.time_range();
            (0..n)
                .map(|i| {
                    if n == 1 {
                        a
                    } else {
                        a + (b - a) * i as f32 / (n - 1) as f32
                    }
                })
                .collect()
        };
        let mut frame = scene.frame();
        let (samples_bytes, trees_bytes) = estimate_bytes(
            scene.triangles().len(),
            frame.positions().len(),
            times.len(),
            &params,
        );
        crate::budget::check(
            || {
                format!(
                    "the space-time kd-tree of {} triangles over {} sampled frames ({} of samples, {} of trees)",
                    scene.triangles().len(),
                    times.len(),
                    crate::budget::human(samples_bytes),
                    crate::budget::human(trees_bytes)
                )
            },
            samples_bytes + trees_bytes,
        )?;
        let samples: Vec<Vec<Vec3A>> = times
            .iter()
            .map(|&t| {
                scene.evaluate(t, &mut frame);
                frame.positions().to_vec()
            })
            .collect();
        let seg = params.segment_frames;
        let mut st = if seg > 0 && times.len() > seg + 1 {
            let t0 = Instant::now();
            let mut segments = Vec::new();
            let mut a = 0;
            while a + 1 < times.len() {
                let b = (a + seg).min(times.len() - 1);
                let mut part = Self::from_samples(
                    scene.triangles(),
                    &times[a..=b],
                    &samples[a..=b],
                    &params.cluster,
                )?;
                part.linear = keys.is_some();
                segments.push(part);
                a = b;
            }
            let mut prep = PrepStats::default();
            for p in &segments {
                prep.decompose_s += p.prep.decompose_s;
                prep.translation_fallbacks += p.prep.translation_fallbacks;
            }
            prep.build_s = t0.elapsed().as_secs_f64() - prep.decompose_s;
            Self {
                times,
                triangle_count: scene.triangles().len(),
                segments,
                prep,
                ..Self::default()
            }
        } else {
            Self::from_samples(scene.triangles(), &times, &samples, &params.cluster)?
        };
        st.linear = keys.is_some();
        Ok(st)
    }

    /// The time segments (empty when the structure is not segmented,
    /// [`SpaceTimeParams::segment_frames`]).
    pub fn segments(&self) -> &[SpaceTimeKd] {
        &self.segments
    }

    /// The structure that traces the current frame: the active segment, or `self`.
    #[inline]
    fn part(&self) -> &SpaceTimeKd {
        self.segments.get(self.active).unwrap_or(self)
    }

    /// Preprocesses explicit samples: `samples[f]` holds every vertex at `times[f]` (strictly
    /// increasing); `samples[0]` is the rest pose.
    pub fn from_samples(
        triangles: &[[u32; 3]],
        times: &[f32],
        samples: &[Vec<Vec3A>],
        params: &ClusterParams,
    ) -> Result<Self> {
        if times.is_empty() || times.len() != samples.len() {
            return Err(Error::arg(
                "samples",
                format!("{} times for {} sampled frames", times.len(), samples.len()),
            ));
        }
        if !times.windows(2).all(|w| w[0] < w[1]) || !times.iter().all(|t| t.is_finite()) {
            return Err(Error::arg(
                "samples",
                "sample times must be finite and increasing",
            ));
        }
        let nv = samples[0].len();
        if samples.iter().any(|s| s.len() != nv)
            || triangles
                .iter()
                .any(|t| t.iter().any(|&v| v as usize >= nv))
        {
            return Err(Error::arg(
                "samples",
                "sampled frames differ in vertex count or an index is out of range",
            ));
        }
        if params.max_clusters == 0 {
            return Err(Error::arg("max_clusters", "must be at least 1"));
        }
        let t0 = Instant::now();
        let dec = if params.max_clusters == 1 || triangles.is_empty() {
            // One cluster: the fit is still made (a rigidly moving scene is one cluster).
            let cluster_of = vec![0u32; triangles.len()];
            let mut p = *params;
            p.max_clusters = 1;
            let mut d = cluster::decompose(samples, triangles, &p);
            if triangles.is_empty() {
                d.transforms = vec![vec![Affine64::IDENTITY; samples.len()]];
                d.cluster_of = cluster_of;
            }
            d
        } else {
            cluster::decompose(samples, triangles, params)
        };
        let decompose_s = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let inverses = cluster::inverses(&dec.transforms);
        let boxes = cluster::spacetime_boxes(samples, triangles, &dec.cluster_of, &inverses);
        let k = dec.cluster_count();
        let mut members = vec![Vec::new(); k];
        for (t, &c) in dec.cluster_of.iter().enumerate() {
            members[c as usize].push(t as u32);
        }
        let trees = build_trees(&boxes, &members)?;
        let mut extent = vec![0.0f64; k];
        for (b, &c) in boxes.iter().zip(&dec.cluster_of) {
            if b.is_valid() {
                let e = &mut extent[c as usize];
                *e = e.max(b.extent().max_element() as f64);
            }
        }
        let build_s = t1.elapsed().as_secs_f64();
        Ok(Self {
            times: times.to_vec(),
            transforms: dec.transforms,
            inverses,
            trees,
            cluster_of: dec.cluster_of,
            extent,
            linear: false,
            triangle_count: triangles.len(),
            current: Vec::new(),
            prep: PrepStats {
                decompose_s,
                build_s,
                history: dec.history,
                translation_fallbacks: dec.translation_fallbacks,
            },
            segments: Vec::new(),
            active: 0,
        })
    }

    /// Number of clusters (summed over the time segments).
    pub fn cluster_count(&self) -> usize {
        self.trees.len() + self.segments.iter().map(|p| p.trees.len()).sum::<usize>()
    }

    /// Cluster of every triangle (empty when segmented: see [`segments`](Self::segments)).
    pub fn cluster_of(&self) -> &[u32] {
        &self.cluster_of
    }

    /// The clusters' transforms at sampled frame `f` (rest pose to frame; none when segmented:
    /// see [`segments`](Self::segments)).
    pub fn transforms_at(&self, f: usize) -> impl Iterator<Item = &Affine64> {
        self.transforms.iter().filter_map(move |v| v.get(f))
    }

    /// The sampled times (of all segments).
    pub fn sampled_times(&self) -> &[f32] {
        &self.times
    }

    /// The per-cluster kd-trees (empty when segmented: see [`segments`](Self::segments)).
    pub fn trees(&self) -> &[KdTree] {
        &self.trees
    }

    /// Preprocessing figures.
    pub fn prep_stats(&self) -> &PrepStats {
        &self.prep
    }

    /// Bytes of heap held, every buffer counted: the cluster trees (nodes and triangle ids
    /// only: no builder scratch is kept), the clusters' transforms and inverses, the sampled
    /// times, the per-cluster and per-triangle arrays, this frame's cluster state and the
    /// preprocessing history, of all time segments.
    pub fn memory_bytes(&self) -> usize {
        use std::mem::size_of;
        let per_sample = |v: &Vec<Vec<Affine64>>| {
            v.capacity() * size_of::<Vec<Affine64>>()
                + v.iter().map(Vec::capacity).sum::<usize>() * size_of::<Affine64>()
        };
        self.segments.capacity() * size_of::<SpaceTimeKd>()
            + self.segments.iter().map(Self::memory_bytes).sum::<usize>()
            + self.trees.capacity() * size_of::<KdTree>()
            + self.trees.iter().map(KdTree::memory_bytes).sum::<usize>()
            + per_sample(&self.transforms)
            + per_sample(&self.inverses)
            + self.times.capacity() * size_of::<f32>()
            + self.extent.capacity() * size_of::<f64>()
            + self.current.capacity() * size_of::<ClusterFrame>()
            + self.cluster_of.capacity() * size_of::<u32>()
            + self.prep.history.capacity() * size_of::<GrowthStep>()
    }

    /// True when the bounds hold at every time, not only at the sampled ones: built with
    /// `sampled_frames = 0` from an animation that is linear between its keys (module docs).
    pub fn exact_between_samples(&self) -> bool {
        self.linear
    }

    /// The state of cluster `c` at time `t`: at a sampled time (or outside the sampled range,
    /// clamped) its sampled map; in between the blend of the two nearest samples with the
    /// widening `ε` of the module docs.
    fn cluster_frame(&self, c: usize, t: f32) -> ClusterFrame {
        let (tr, inv) = (&self.transforms[c], &self.inverses[c]);
        let bounds = &self.trees[c].bounds;
        let i = self.times.partition_point(|&x| x <= t);
        let at = |f: usize| ClusterFrame {
            world: cluster::world_box(bounds, &tr[f]),
            inv: inv[f],
            slack: 0.0,
        };
        if i == 0 {
            return at(0);
        }
        let lo = i - 1;
        if self.times[lo] == t || i == self.times.len() {
            return at(lo);
        }
        let (ta, tb) = (self.times[lo] as f64, self.times[i] as f64);
        let s = (t as f64 - ta) / (tb - ta);
        let world = cluster::world_box(bounds, &tr[lo]).union(cluster::world_box(bounds, &tr[i]));
        let (inv_used, eps) = match tr[lo].lerp(&tr[i], s).inverse() {
            Some(mi) => {
                let a = mi.m * tr[i].m;
                (mi, s * norm_inf(a - DMat3::IDENTITY) * self.extent[c])
            }
            None => {
                let j = if s < 0.5 { lo } else { i };
                let r = bounds.min.abs().max(bounds.max.abs()).max_element() as f64;
                let dev = |f: usize| {
                    let m = inv[j].m * tr[f].m;
                    let b = inv[j].apply(tr[f].b);
                    norm_inf(m - DMat3::IDENTITY) * r + b.abs().max_element()
                };
                (inv[j], (1.0 - s) * dev(lo) + s * dev(i))
            }
        };
        let w = world.min.abs().max(world.max.abs()).max_element() as f64;
        let rounding = norm_inf(inv_used.m) * 16.0 * f32::EPSILON as f64 * 0.5 * w;
        let slack = ((eps + rounding) * (1.0 + 1e-3)) as f32;
        ClusterFrame {
            world,
            inv: inv_used,
            slack: if slack.is_finite() { slack } else { f32::MAX },
        }
    }
}

/// `‖m‖∞`, the largest absolute row sum.
fn norm_inf(m: DMat3) -> f64 {
    let t = m.transpose();
    [t.x_axis, t.y_axis, t.z_axis]
        .iter()
        .map(|r| r.abs().element_sum())
        .fold(0.0, f64::max)
}

fn build_trees(boxes: &[Aabb], members: &[Vec<u32>]) -> Result<Vec<KdTree>> {
    use rayon::prelude::*;
    members
        .par_iter()
        .map(|m| KdTree::build(boxes, m))
        .collect()
}

impl Accel for SpaceTimeKd {
    type Scratch = SpaceTimeScratch;

    fn name(&self) -> String {
        "spacetime".into()
    }

    fn update(&mut self, frame: &Frame) -> Result<UpdateStats> {
        if self.times.is_empty() {
            return Err(Error::arg(
                "accel",
                "the space-time kd-tree is built from the whole animation: use \
                 SpaceTimeKd::build(scene, params) (AccelKind::visit)",
            ));
        }
        if frame.len() != self.triangle_count {
            return Err(Error::arg(
                "frame",
                format!(
                    "frame has {} triangles, the space-time kd-tree was built for {}",
                    frame.len(),
                    self.triangle_count
                ),
            ));
        }
        let t = frame.time();
        if !t.is_finite() {
            return Err(Error::arg("frame", "frame time is not finite"));
        }
        if !self.segments.is_empty() {
            // The last segment starting at or before `t` (a shared boundary sample belongs to
            // the later segment, where it is a sampled time too; earlier times clamp to 0).
            let i = self
                .segments
                .partition_point(|p| p.times[0] <= t)
                .saturating_sub(1);
            self.active = i;
            let mut stats = self.segments[i].update(frame)?;
            stats.memory_bytes = self.memory_bytes();
            return Ok(stats);
        }
        let mut current = std::mem::take(&mut self.current);
        current.clear();
        current.extend((0..self.trees.len()).map(|c| self.cluster_frame(c, t)));
        self.current = current;
        Ok(UpdateStats {
            memory_bytes: self.memory_bytes(),
            nodes: self.trees.iter().map(|t| t.nodes.len()).sum(),
            refs: self.trees.iter().map(|t| t.refs.len()).sum(),
        })
    }

    fn intersect(&self, frame: &Frame, ray: &Ray, s: &mut SpaceTimeScratch) -> Option<Hit> {
        let p = self.part();
        traverse::intersect(&p.trees, &p.current, frame, ray, s, false)
    }

    fn occluded(&self, frame: &Frame, ray: &Ray, s: &mut SpaceTimeScratch) -> bool {
        let p = self.part();
        traverse::intersect(&p.trees, &p.current, frame, ray, s, true).is_some()
    }

    fn trace_tile(
        &self,
        frame: &Frame,
        tile: &TileRays,
        out: &mut [Option<Hit>],
        s: &mut SpaceTimeScratch,
    ) {
        let p = self.part();
        packet::trace_tile(&p.trees, &p.current, frame, tile, out, s);
        // Rays past the last full row (a tile whose ray count is not a multiple of its width,
        // e.g. the packed shadow rays of the full shading mode) go one by one.
        let full = (tile.height() as usize * tile.width as usize).min(out.len());
        for (i, o) in out.iter_mut().enumerate().skip(full) {
            *o = self.intersect(frame, &tile.ray(i), s);
        }
    }
}

/// The baseline the space-time kd-tree is measured against: the same box kd-tree and traversal,
/// rebuilt from every frame's triangle boxes (one cluster, identity transform), keeping the
/// builder's scratch from frame to frame.
#[derive(Clone, Debug, Default)]
pub struct PerFrameBoxKd {
    inner: SpaceTimeKd,
    boxes: Vec<Aabb>,
    items: Vec<u32>,
    scratch: KdBuildScratch,
}

impl Accel for PerFrameBoxKd {
    type Scratch = SpaceTimeScratch;

    fn name(&self) -> String {
        "box-kd-per-frame".into()
    }

    fn update(&mut self, frame: &Frame) -> Result<UpdateStats> {
        self.boxes.clear();
        self.boxes
            .extend((0..frame.len() as u32).map(|i| frame.tri_bounds(i).unwrap_or(Aabb::EMPTY)));
        self.items.clear();
        self.items.extend(0..frame.len() as u32);
        let inner = &mut self.inner;
        if inner.trees.len() != 1 {
            inner.trees = vec![KdTree::default()];
        }
        inner.trees[0].rebuild(&self.boxes, &self.items, &mut self.scratch)?;
        inner.times = vec![frame.time()];
        inner.transforms = vec![vec![Affine64::IDENTITY]];
        inner.inverses = vec![vec![Affine64::IDENTITY]];
        inner.triangle_count = frame.len();
        inner.cluster_of.clear();
        inner.cluster_of.resize(frame.len(), 0);
        let mut stats = inner.update(frame)?;
        stats.memory_bytes += self.boxes.capacity() * std::mem::size_of::<Aabb>()
            + self.items.capacity() * 4
            + self.scratch.memory_bytes();
        Ok(stats)
    }

    fn intersect(&self, frame: &Frame, ray: &Ray, s: &mut SpaceTimeScratch) -> Option<Hit> {
        self.inner.intersect(frame, ray, s)
    }

    fn occluded(&self, frame: &Frame, ray: &Ray, s: &mut SpaceTimeScratch) -> bool {
        self.inner.occluded(frame, ray, s)
    }

    fn trace_tile(
        &self,
        frame: &Frame,
        tile: &TileRays,
        out: &mut [Option<Hit>],
        s: &mut SpaceTimeScratch,
    ) {
        self.inner.trace_tile(frame, tile, out, s)
    }
}

/// Triangles per cluster assumed by [`estimate_bytes`] for the cluster transforms.
const EST_TRIANGLES_PER_CLUSTER: u64 = 16;

/// Bytes [`SpaceTimeKd::build`] from `samples` frames of `vertices` vertices holds at its peak,
/// checked against the memory budget before the frames are evaluated: the sampled positions (16
/// bytes per vertex and frame, freed after the build) and, per time segment
/// ([`SpaceTimeParams::segment_frames`]), the cluster trees (the kd-tree's estimate per
/// triangle, `crate::accel::kdtree`), the cluster ids and two `Affine64` transforms per cluster
/// and sample, at one cluster per [`EST_TRIANGLES_PER_CLUSTER`] triangles or more. Returns
/// `(samples, trees)`; `tests/budget.rs` checks `trees` against [`SpaceTimeKd::memory_bytes`].
fn estimate_bytes(
    triangles: usize,
    vertices: usize,
    samples: usize,
    params: &SpaceTimeParams,
) -> (u64, u64) {
    let (n, s) = (triangles as u64, samples as u64);
    let seg = params.segment_frames as u64;
    let segments = if seg > 0 && s > seg + 1 {
        (s - 1).div_ceil(seg)
    } else {
        1
    };
    let per_segment_samples = if segments > 1 { seg + 1 } else { s };
    let clusters = n.div_ceil(EST_TRIANGLES_PER_CLUSTER);
    let affine = 2 * std::mem::size_of::<Affine64>() as u64;
    let trees = segments
        * (crate::accel::kdtree::estimate_bytes(triangles)
            + 4 * n
            + clusters * per_segment_samples * affine);
    (s * vertices as u64 * 16, trees)
}
