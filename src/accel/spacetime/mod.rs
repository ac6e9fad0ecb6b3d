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
//! **Between sampled frames** the bounds are not guaranteed: a triangle's rest-space position at an
//! in-between time can leave its box (and the blended transform differs from the best fit), so
//! hits can be missed. At the sampled times the structure is exact. The number of sampled frames
//! is the knob ([`SpaceTimeParams::sampled_frames`]); the tests measure the disagreements it
//! leaves at in-between times.

pub mod build;
pub mod cluster;
pub mod fit;
pub mod traverse;

pub use build::KdTree;
pub use cluster::{ClusterParams, Decomposition, GrowthStep};
pub use fit::{Affine64, FitKind};

use super::{Accel, Counters, Scratch, UpdateStats};
use crate::error::{Error, Result};
use crate::math::{Aabb, Hit, Ray};
use crate::scene::{Frame, Scene};
use glam::Vec3A;
use std::time::Instant;
use traverse::ClusterFrame;

/// Entries of the per-ray mailbox (recently tested triangles).
pub const MAILBOX: usize = 16;

/// Knobs of the space-time kd-tree.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SpaceTimeParams {
    /// Frames sampled for the bounds, evenly spread over the scene's time range; `0` samples
    /// every frame of the scene (`Scene::frame_time(0..frame_count)`), which makes every frame
    /// time exact.
    pub sampled_frames: usize,
    /// The clustering.
    pub cluster: ClusterParams,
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

/// Per-thread state: the kd stack, the top-level order, a mailbox and the counters.
#[derive(Clone, Debug)]
pub struct SpaceTimeScratch {
    pub(crate) stack: Vec<(usize, f32, f32)>,
    pub(crate) order: Vec<(f32, u32)>,
    pub(crate) mailbox: [u32; MAILBOX],
    pub(crate) mail_next: usize,
    counters: Counters,
}

impl Default for SpaceTimeScratch {
    fn default() -> Self {
        Self {
            stack: Vec::with_capacity(64),
            order: Vec::new(),
            mailbox: [u32::MAX; MAILBOX],
            mail_next: 0,
            counters: Counters::default(),
        }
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
    triangle_count: usize,
    /// This frame's cluster state.
    current: Vec<ClusterFrame>,
    prep: PrepStats,
}

impl SpaceTimeKd {
    /// Preprocesses `scene`: samples its frames, decomposes the motion, builds the trees.
    pub fn build(scene: &Scene, params: SpaceTimeParams) -> Result<Self> {
        let times: Vec<f32> = if params.sampled_frames == 0 {
            (0..scene.frame_count())
                .map(|f| scene.frame_time(f))
                .collect()
        } else {
            let n = params.sampled_frames;
            let (a, b) = scene.time_range;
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
        let samples: Vec<Vec<Vec3A>> = times
            .iter()
            .map(|&t| {
                scene.evaluate(t, &mut frame);
                frame.positions.clone()
            })
            .collect();
        Self::from_samples(&scene.triangles, &times, &samples, &params.cluster)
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
        let build_s = t1.elapsed().as_secs_f64();
        Ok(Self {
            times: times.to_vec(),
            transforms: dec.transforms,
            inverses,
            trees,
            cluster_of: dec.cluster_of,
            triangle_count: triangles.len(),
            current: Vec::new(),
            prep: PrepStats {
                decompose_s,
                build_s,
                history: dec.history,
                translation_fallbacks: dec.translation_fallbacks,
            },
        })
    }

    /// Number of clusters.
    pub fn cluster_count(&self) -> usize {
        self.trees.len()
    }

    /// Cluster of every triangle.
    pub fn cluster_of(&self) -> &[u32] {
        &self.cluster_of
    }

    /// The clusters' transforms at sampled frame `f` (rest pose to frame).
    pub fn transforms_at(&self, f: usize) -> impl Iterator<Item = &Affine64> {
        self.transforms.iter().filter_map(move |v| v.get(f))
    }

    /// The sampled times.
    pub fn sampled_times(&self) -> &[f32] {
        &self.times
    }

    /// The per-cluster kd-trees.
    pub fn trees(&self) -> &[KdTree] {
        &self.trees
    }

    /// Preprocessing figures.
    pub fn prep_stats(&self) -> &PrepStats {
        &self.prep
    }

    /// Bytes held (trees, transforms, per-frame state).
    pub fn memory_bytes(&self) -> usize {
        self.trees.iter().map(KdTree::memory_bytes).sum::<usize>()
            + self.transforms.iter().map(|v| v.capacity()).sum::<usize>()
                * std::mem::size_of::<Affine64>()
                * 2
            + self.current.capacity() * std::mem::size_of::<ClusterFrame>()
            + self.cluster_of.capacity() * 4
    }

    /// The transform of cluster `c` at time `t`: the sampled one at a sampled time, else the
    /// entry-wise blend of the two nearest samples (the nearer sample when the blend is near
    /// singular); clamped outside the sampled range.
    fn transform_at(&self, c: usize, t: f32) -> (Affine64, Affine64) {
        let tr = &self.transforms[c];
        let inv = &self.inverses[c];
        let i = self.times.partition_point(|&x| x <= t);
        if i == 0 {
            return (tr[0], inv[0]);
        }
        let lo = i - 1;
        if self.times[lo] == t || i == self.times.len() {
            return (tr[lo], inv[lo]);
        }
        let (ta, tb) = (self.times[lo] as f64, self.times[i] as f64);
        let s = (t as f64 - ta) / (tb - ta);
        let m = tr[lo].lerp(&tr[i], s);
        match m.inverse() {
            Some(mi) => (m, mi),
            None if s < 0.5 => (tr[lo], inv[lo]),
            None => (tr[i], inv[i]),
        }
    }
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
                 SpaceTimeKd::build(scene, params) (AccelKind::visit_scene)",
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
        let t = frame.time;
        if !t.is_finite() {
            return Err(Error::arg("frame", "frame time is not finite"));
        }
        self.current.clear();
        for c in 0..self.trees.len() {
            let (m, inv) = self.transform_at(c, t);
            self.current.push(ClusterFrame {
                world: cluster::world_box(&self.trees[c].bounds, &m),
                inv,
            });
        }
        Ok(UpdateStats {
            memory_bytes: self.memory_bytes(),
            nodes: self.trees.iter().map(|t| t.nodes.len()).sum(),
            refs: self.trees.iter().map(|t| t.refs.len()).sum(),
        })
    }

    fn intersect(&self, frame: &Frame, ray: &Ray, s: &mut SpaceTimeScratch) -> Option<Hit> {
        traverse::intersect(&self.trees, &self.current, frame, ray, s, false)
    }

    fn occluded(&self, frame: &Frame, ray: &Ray, s: &mut SpaceTimeScratch) -> bool {
        traverse::intersect(&self.trees, &self.current, frame, ray, s, true).is_some()
    }
}

/// The baseline the space-time kd-tree is measured against: the same box kd-tree and traversal,
/// rebuilt from every frame's triangle boxes (one cluster, identity transform).
#[derive(Clone, Debug, Default)]
pub struct PerFrameBoxKd {
    inner: SpaceTimeKd,
    boxes: Vec<Aabb>,
    items: Vec<u32>,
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
        inner.trees[0].rebuild(&self.boxes, &self.items)?;
        inner.times = vec![frame.time];
        inner.transforms = vec![vec![Affine64::IDENTITY]];
        inner.inverses = vec![vec![Affine64::IDENTITY]];
        inner.triangle_count = frame.len();
        inner.cluster_of.clear();
        inner.cluster_of.resize(frame.len(), 0);
        inner.update(frame)
    }

    fn intersect(&self, frame: &Frame, ray: &Ray, s: &mut SpaceTimeScratch) -> Option<Hit> {
        self.inner.intersect(frame, ray, s)
    }

    fn occluded(&self, frame: &Frame, ray: &Ray, s: &mut SpaceTimeScratch) -> bool {
        self.inner.occluded(frame, ray, s)
    }
}
