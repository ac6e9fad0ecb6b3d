//! Motion decomposition by k-means clustering of triangles (Günther, Friedrich, Wald, Seidel,
//! Slusallek, "Ray Tracing Animated Scenes using Motion Decomposition", EG 2006; lecture notes,
//! "The Clustering Algorithm").
//!
//! A triangle `t` is represented by its midpoints `m_t^f` over the clustering frames `f`, its rest
//! pose being the first sampled frame. The distance of `t` to cluster `C` is the residual of the
//! cluster's motion, `r(t, C) = Σ_f ‖A_C^f·m_t^0 − m_t^f‖²`, with `A_C^f` the least-squares affine
//! map of the cluster's vertices ([`super::fit`]). Lloyd iterations alternate assignment
//! (`argmin_C r(t, C)`) and refitting. Clusters are grown from one: each insertion seeds a
//! cluster at the triangle with the largest residual (with a connected patch of its neighbours,
//! so the seed fit has enough points and follows one surface) and re-runs Lloyd. The assignment distance adds a small
//! spatial term, `w·Σ_f ‖m_t^f − c_C^f‖²` (`c_C^f` the cluster's centroid at frame `f`,
//! [`ClusterParams::spatial_weight`]), which keeps clusters compact: with the residual alone, the
//! first well-fitting cluster of `marbles` took triangles of other marbles (whose motion it
//! explained better than the compromise fit of the rest) and the growth stalled at 4 clusters.
//!
//! **Rigid pieces first**: when the mesh has `2..=max_components` connected components (of
//! `seed_size` triangles on average at least) and each moves rigidly (every residual within `residual_tol`), the components are the clusters and
//! the growth below is skipped ([`ClusterParams::max_components`]): a growth capped at
//! `max_clusters` would otherwise merge rigid objects (166 marbles at 100K triangles) into
//! clusters whose boxes sweep their whole paths.
//!
//! **Termination rule** (the paper's is not published): grow until every triangle's residual
//! displacement is below `residual_tol × scene diagonal` (the motion is captured: rigid scenes
//! stop at one cluster per object), or `max_clusters` is reached, or the mean residual
//! displacement has not improved by `min_improvement` for `patience` insertions (the lecture
//! notes' "until the enhancement is below a threshold"); the last clustering is kept. The
//! *largest* residual was tried first as the signal and is too noisy (on `wave` it stalled at 5
//! clusters).
//!
//! A cost model ([`two_level_cost`]: every ray tests every cluster box; a ray reaching a cluster
//! pays an entry and a log-depth descent; plus the expected number of space-time boxes it
//! pierces, `Σ SA(B_t)/SA(root)`) is computed at every step and recorded in the history; keeping
//! the clustering of lowest estimated cost is the option [`ClusterParams::select_lowest_cost`],
//! off by default because it misjudges deforming scenes. Measured with
//! `cargo run --release --features stats --example spacetime_growth` (6K triangles, 64² camera
//! rays at the middle frame, tri tests per ray for forced 1 / 4 / 8 / 16 / 32 clusters):
//!
//! | scene | estimated cost | measured tri tests/ray |
//! |---|---|---|
//! | wave | 763 / 1773 / 2599 / 2759 / 2995 | 143 / 157 / 130 / 42 / 27 |
//! | marbles | 4359 / 7046 / 9671 / 401 / 396 | 3720 / 4436 / 3900 / 4.1 / 3.7 |
//! | twister | 7332 / 10516 / 923 / 326 / 287 | 3948 / 9356 / 32 / 4.7 / 2.4 |
//! | explode | 325 / 408 / 479 / 675 / 1389 | 143 / 80 / 78 / 71 / 269 |
//!
//! The estimate follows the measurements on the articulated and rigid scenes but rises on `wave`
//! where the tests fall 5×, and it is not monotone during growth on any of them (first
//! insertions make compromise fits worse before whole parts separate), so stopping at its first
//! rise stalled at one cluster.
//!
//! The cap `max_clusters` against the packet traversal, 16K triangles (`cargo run --release
//! --features stats --example spacetime_growth 16000 8,16,32,64,128`: tiles of 4-ray packets,
//! 256² at the middle frame, all frames sampled; growth capped at the given count, default rule
//! otherwise; measured before the rigid-components pass, which now gives marbles its 27 clusters
//! at every cap). Tests count every lane a packet tests; steps include the top-level box tests:
//!
//! | scene, cap | 8 | 16 | 32 | 64 | 128 |
//! |---|---|---|---|---|---|
//! | wave: clusters, prep s | 8, 0.6 | 16, 1.1 | 32, 3.0 | 64, 9.1 | 128, 36.6 |
//! | wave: tests / steps per ray | 211 / 184 | 69 / 90 | 52 / 81 | 40 / 72 | 26 / 50 |
//! | marbles: clusters, prep s | 8, 0.9 | 16, 2.0 | 27, 3.2 | 27, 2.8 | 27, 3.1 |
//! | marbles: tests / steps | 15166 / 107 | 10997 / 107 | 4.2 / 11.6 | 4.2 / 11.6 | 4.2 / 11.6 |
//! | twister: clusters, prep s | 8, 0.9 | 16, 1.8 | 32, 5.7 | 64, 12.5 | 68, 14.0 |
//! | twister: tests / steps | 112 / 27 | 16.7 / 17.3 | 5.5 / 15.3 | 5.2 / 16.2 | 5.2 / 16.3 |
//! | explode: clusters, prep s | 8, 1.1 | 16, 3.0 | 32, 7.1 | 64, 13.7 | 74, 18.9 |
//! | explode: tests / steps | 186 / 291 | 188 / 334 | 154 / 398 | 293 / 519 | 1316 / 607 |
//!
//! So the default cap of 32 is kept: on the articulated scene the tests flatten beyond it
//! (5.5 → 5.2) while the preprocessing doubles per doubling of the cap (the growth refits every
//! cluster after each insertion, `O(K²·N)`); rigid scenes stop by the residual rule (or the
//! components pass) below any cap; incoherent motion (`explode`) gets worse with more clusters
//! (each cluster's box sweeps its fragments' paths), and the deforming sheet (`wave`) would need
//! hundreds of clusters (tests still 26 per ray at 128): the space-time structure is the wrong
//! tool for it, as for `explode`.

use super::fit::{Affine64, FitAccum, FitKind};
use crate::math::Aabb;
use glam::{DVec3, Vec3A};
use rayon::prelude::*;

/// Knobs of the clustering.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClusterParams {
    /// Upper bound on the number of clusters.
    pub max_clusters: usize,
    /// Frames (evenly chosen among the sampled ones) used for the k-means distances.
    pub cluster_frames: usize,
    /// Lloyd iterations after each insertion.
    pub lloyd_iterations: usize,
    /// Triangles (a connected patch around the worst one) that seed a new cluster.
    pub seed_size: usize,
    /// Stop when every residual displacement is below this fraction of the scene diagonal.
    pub residual_tol: f64,
    /// Insertions without a relative improvement of the mean residual displacement by
    /// `min_improvement` before giving up.
    pub patience: usize,
    /// See `patience`.
    pub min_improvement: f64,
    /// Weight `w` of the spatial term of the k-means distance (see `decompose`): without it a
    /// cluster that fits well steals triangles from all over the scene whose motion it happens
    /// to explain better than a poor compromise fit, and its box grows to the whole scene.
    pub spatial_weight: f64,
    /// Keep the clustering of lowest estimated cost seen during growth (`true`), or the last one.
    pub select_lowest_cost: bool,
    /// Compute the estimated cost at every step even when it does not select (for reports; it
    /// costs a fit over all sampled frames per step).
    pub record_cost: bool,
    /// Try the connected components first, when there are between 2 and this many (and no
    /// more than one per `seed_size` triangles): if each moves rigidly (every residual below
    /// `residual_tol`), they are the clusters and the growth is skipped (`0` disables).
    pub max_components: usize,
}

impl Default for ClusterParams {
    fn default() -> Self {
        Self {
            max_clusters: 32,
            cluster_frames: 12,
            lloyd_iterations: 4,
            seed_size: 32,
            residual_tol: 1e-6,
            patience: 4,
            min_improvement: 0.01,
            spatial_weight: 0.05,
            select_lowest_cost: false,
            record_cost: false,
            max_components: 4096,
        }
    }
}

/// One step of the growth, for reports and the termination-rule measurements.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GrowthStep {
    pub clusters: usize,
    /// Mean residual displacement of the triangle midpoints, relative to the scene diagonal.
    pub mean_residual: f64,
    /// Largest residual displacement of any triangle midpoint, relative to the scene diagonal.
    pub max_residual: f64,
    /// The estimated two-level cost ([`two_level_cost`]); NaN unless
    /// [`ClusterParams::record_cost`] or [`ClusterParams::select_lowest_cost`] is set.
    pub cost: f64,
}

/// The result: a cluster per triangle and the transforms of every cluster at every sampled frame.
#[derive(Clone, Debug)]
pub(crate) struct Decomposition {
    /// Cluster of every triangle.
    pub cluster_of: Vec<u32>,
    /// `transforms[c][f]`: rest pose (sampled frame 0) to sampled frame `f`.
    pub transforms: Vec<Vec<Affine64>>,
    /// Number of fits that fell back to translation only.
    pub translation_fallbacks: usize,
    /// The growth history (clusters, residual, cost) up to the stop.
    pub history: Vec<GrowthStep>,
}

impl Decomposition {
    /// Number of clusters.
    pub(crate) fn cluster_count(&self) -> usize {
        self.transforms.len()
    }
}

/// Midpoint of triangle `t` in `pos`.
#[inline]
fn mid(pos: &[Vec3A], t: [u32; 3]) -> DVec3 {
    (pos[t[0] as usize].as_dvec3() + pos[t[1] as usize].as_dvec3() + pos[t[2] as usize].as_dvec3())
        / 3.0
}

/// Fits every cluster's transform at every frame in `frames` (indices into `samples`).
fn fit_all(
    samples: &[Vec<Vec3A>],
    tris: &[[u32; 3]],
    cluster_of: &[u32],
    k: usize,
    frames: &[usize],
) -> (Vec<Vec<Affine64>>, usize) {
    let rest = &samples[0];
    let per_frame: Vec<(Vec<Affine64>, usize)> = frames
        .par_iter()
        .map(|&f| {
            let mut acc = vec![FitAccum::default(); k];
            let cur = &samples[f];
            for (t, &c) in tris.iter().zip(cluster_of) {
                let a = &mut acc[c as usize];
                for &v in t {
                    a.add(rest[v as usize].as_dvec3(), cur[v as usize].as_dvec3());
                }
            }
            let mut fallbacks = 0;
            let fits = acc
                .iter()
                .map(|a| {
                    if f == 0 {
                        return Affine64::IDENTITY;
                    }
                    let (m, kind) = a.solve();
                    if kind == FitKind::Translation && a.count() > 0 {
                        fallbacks += 1;
                    }
                    m
                })
                .collect();
            (fits, fallbacks)
        })
        .collect();
    let fallbacks = per_frame.iter().map(|p| p.1).sum();
    let mut out = vec![Vec::with_capacity(frames.len()); k];
    for (fits, _) in per_frame {
        for (c, m) in fits.into_iter().enumerate() {
            out[c].push(m);
        }
    }
    (out, fallbacks)
}

/// Per-triangle midpoints at the clustering frames.
struct Mids {
    /// `mids[i][t]` at clustering frame `i` (`i = 0` is the rest pose).
    mids: Vec<Vec<DVec3>>,
}

impl Mids {
    fn residual(&self, t: usize, a: &[Affine64]) -> (f64, f64) {
        let p = self.mids[0][t];
        let mut sum = 0.0;
        let mut max: f64 = 0.0;
        for (m, tf) in a.iter().zip(&self.mids) {
            let e = (m.apply(p) - tf[t]).length_squared();
            sum += e;
            max = max.max(e);
        }
        (sum, max.sqrt())
    }
}

/// Cluster centroids of the midpoints at every clustering frame: `out[c][i]`.
fn centroids(mids: &Mids, cluster_of: &[u32], k: usize) -> Vec<Vec<DVec3>> {
    let nf = mids.mids.len();
    let mut sum = vec![vec![DVec3::ZERO; nf]; k];
    let mut n = vec![0usize; k];
    for (t, &c) in cluster_of.iter().enumerate() {
        n[c as usize] += 1;
        for (i, m) in mids.mids.iter().enumerate() {
            sum[c as usize][i] += m[t];
        }
    }
    for (s, &n) in sum.iter_mut().zip(&n) {
        for v in s.iter_mut() {
            *v /= n.max(1) as f64;
        }
    }
    sum
}

/// Assigns every triangle to the cluster of least distance `r(t, C) + w·Σ_f ‖m_t^f − c_C^f‖²`
/// (residual plus the spatial weight times the distance to the cluster's centroid track);
/// returns the per-triangle (residual sum to its cluster, max displacement) and whether anything
/// changed.
fn assign(
    mids: &Mids,
    fits: &[Vec<Affine64>],
    cents: &[Vec<DVec3>],
    w: f64,
    cluster_of: &mut [u32],
) -> (Vec<(f64, f64)>, bool) {
    let res: Vec<(u32, f64, f64)> = (0..cluster_of.len())
        .into_par_iter()
        .map(|t| {
            let mut best = (0u32, f64::INFINITY, f64::INFINITY);
            let mut best_d = f64::INFINITY;
            for (c, a) in fits.iter().enumerate() {
                let mut d: f64 = 0.0;
                if w > 0.0 {
                    for (m, cf) in mids.mids.iter().zip(&cents[c]) {
                        d += (m[t] - *cf).length_squared();
                    }
                    d *= w;
                }
                if d >= best_d {
                    continue;
                }
                let (s, m) = mids.residual(t, a);
                if s + d < best_d {
                    best_d = s + d;
                    best = (c as u32, s, m);
                }
            }
            best
        })
        .collect();
    let mut changed = false;
    let out = res
        .iter()
        .zip(cluster_of.iter_mut())
        .map(|(&(c, s, m), slot)| {
            changed |= *slot != c;
            *slot = c;
            (s, m)
        })
        .collect();
    (out, changed)
}

/// The connected components (triangles sharing a vertex) as clusters, when there are
/// `2..=max_components` of them and each moves rigidly: every midpoint's residual under its
/// component's fit at the clustering frames is within `residual_tol × diag`. Returns the
/// clustering, its size and its growth step.
fn rigid_components(
    adj: &VertexTris,
    tris: &[[u32; 3]],
    samples: &[Vec<Vec3A>],
    mids: &Mids,
    cframes: &[usize],
    diag: f64,
    p: &ClusterParams,
) -> Option<(Vec<u32>, usize, GrowthStep)> {
    let nt = tris.len();
    // Pieces must average `seed_size` triangles: fragments of a few triangles each (`explode`)
    // would make a top level of thousands of clusters.
    let limit = p.max_components.min(nt / p.seed_size.max(1));
    let mut comp = vec![u32::MAX; nt];
    let mut k = 0u32;
    let mut queue = Vec::new();
    for start in 0..nt {
        if comp[start] != u32::MAX {
            continue;
        }
        if k as usize >= limit {
            return None;
        }
        comp[start] = k;
        queue.clear();
        queue.push(start as u32);
        while let Some(t) = queue.pop() {
            for &v in &tris[t as usize] {
                for &u in adj.around(v) {
                    if comp[u as usize] == u32::MAX {
                        comp[u as usize] = k;
                        queue.push(u);
                    }
                }
            }
        }
        k += 1;
    }
    let k = k as usize;
    if k < 2 {
        return None;
    }
    let (fits, _) = fit_all(samples, tris, &comp, k, cframes);
    let res: Vec<f64> = (0..nt)
        .into_par_iter()
        .map(|t| mids.residual(t, &fits[comp[t] as usize]).1)
        .collect();
    let max_res = res.iter().copied().fold(0.0, f64::max) / diag;
    (max_res <= p.residual_tol).then(|| {
        let step = GrowthStep {
            clusters: k,
            mean_residual: res.iter().sum::<f64>() / (nt as f64 * diag),
            max_residual: max_res,
            cost: f64::NAN,
        };
        (comp, k, step)
    })
}

/// Triangles around each vertex (compressed rows).
struct VertexTris {
    start: Vec<u32>,
    tris: Vec<u32>,
}

impl VertexTris {
    fn new(tris: &[[u32; 3]], nv: usize) -> Self {
        let mut start = vec![0u32; nv + 1];
        for t in tris {
            for &v in t {
                start[v as usize + 1] += 1;
            }
        }
        for i in 0..nv {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut out = vec![0u32; start[nv] as usize];
        for (i, t) in tris.iter().enumerate() {
            for &v in t {
                out[fill[v as usize] as usize] = i as u32;
                fill[v as usize] += 1;
            }
        }
        Self { start, tris: out }
    }
    fn around(&self, v: u32) -> &[u32] {
        &self.tris[self.start[v as usize] as usize..self.start[v as usize + 1] as usize]
    }
}

/// The seed of a new cluster: up to `n` triangles reached from `seed` by breadth-first search
/// over shared vertices (a patch of the same connected surface, so a rigid part's seed fit is
/// its exact motion).
fn seed_patch(adj: &VertexTris, tris: &[[u32; 3]], seed: usize, n: usize) -> Vec<usize> {
    let mut out = vec![seed];
    let mut seen = std::collections::HashSet::from([seed]);
    let mut i = 0;
    while i < out.len() && out.len() < n {
        let t = out[i];
        i += 1;
        for &v in &tris[t] {
            for &u in adj.around(v) {
                if out.len() < n && seen.insert(u as usize) {
                    out.push(u as usize);
                }
            }
        }
    }
    out
}

/// Renumbers clusters densely, dropping empty ones; returns the new count.
fn compact(cluster_of: &mut [u32], k: usize) -> usize {
    let mut map = vec![u32::MAX; k];
    let mut n = 0u32;
    for c in cluster_of.iter_mut() {
        let m = &mut map[*c as usize];
        if *m == u32::MAX {
            *m = n;
            n += 1;
        }
        *c = *m;
    }
    n as usize
}

/// The space-time box of every triangle in its cluster's rest space: the bounds of
/// `A_C^f⁻¹·v^f` over the sampled frames `f`, computed in f64 and rounded outwards.
/// `inverses[c][f]` are the inverse transforms.
pub(crate) fn spacetime_boxes(
    samples: &[Vec<Vec3A>],
    tris: &[[u32; 3]],
    cluster_of: &[u32],
    inverses: &[Vec<Affine64>],
) -> Vec<Aabb> {
    tris.par_iter()
        .zip(cluster_of.par_iter())
        .map(|(t, &c)| {
            let mut lo = DVec3::splat(f64::INFINITY);
            let mut hi = DVec3::splat(f64::NEG_INFINITY);
            for (pos, inv) in samples.iter().zip(&inverses[c as usize]) {
                for &v in t {
                    let p = pos[v as usize];
                    if !p.is_finite() {
                        continue;
                    }
                    let l = inv.apply(p.as_dvec3());
                    lo = lo.min(l);
                    hi = hi.max(l);
                }
            }
            round_out(lo, hi)
        })
        .collect()
}

/// The f64 box `[lo, hi]` as an f32 box that contains it: padded by `2.5·10⁻⁷` of its magnitude
/// (more than the f32 rounding, half an ulp ≈ `6·10⁻⁸`, plus the f64 transform's error), so
/// rounding the padded bounds to f32 still encloses `[lo, hi]`.
pub(crate) fn round_out(lo: DVec3, hi: DVec3) -> Aabb {
    if !(lo.cmple(hi).all() && lo.is_finite() && hi.is_finite()) {
        return Aabb::EMPTY;
    }
    let mag = lo.abs().max(hi.abs()).max_element();
    let pad = DVec3::splat(mag * 2.5e-7 + 1e-30);
    Aabb::new((lo - pad).as_vec3a(), (hi + pad).as_vec3a())
}

/// Cost constants of [`two_level_cost`] (in units of one kd traversal step ≈ 15).
const C_TOP: f64 = 3.0;
const C_ENTER: f64 = 30.0;
const C_STEP: f64 = 15.0;
const C_TRI: f64 = 20.0;

/// Estimated cost of a ray through the two-level structure (surface-area heuristic): each ray
/// tests every cluster's world box (`C_TOP·K`); a ray reaching cluster `C` (probability
/// `SA_world(C)/SA_scene`) pays the entry and a descent of `log₂ N_C` steps; and the expected
/// triangle tests are the space-time boxes it pierces, `Σ_t SA(B_t)/SA(R_C)` per cluster reached.
pub(crate) fn two_level_cost(
    samples: &[Vec<Vec3A>],
    tris: &[[u32; 3]],
    cluster_of: &[u32],
    transforms: &[Vec<Affine64>],
    boxes: &[Aabb],
) -> f64 {
    let k = transforms.len();
    let mut root = vec![Aabb::EMPTY; k];
    let mut fuzzy_sa = vec![0.0f64; k];
    let mut n = vec![0usize; k];
    for ((b, &c), _) in boxes.iter().zip(cluster_of).zip(tris) {
        let c = c as usize;
        root[c] = root[c].union(*b);
        fuzzy_sa[c] += b.surface_area() as f64;
        n[c] += 1;
    }
    let mut scene = Aabb::EMPTY;
    for s in samples {
        for p in s.iter().filter(|p| p.is_finite()) {
            scene = scene.grow(*p);
        }
    }
    let s_scene = (scene.surface_area() as f64).max(1e-30);
    let mut cost = C_TOP * k as f64;
    for c in 0..k {
        if n[c] == 0 || !root[c].is_valid() {
            continue;
        }
        let mut sa_w = 0.0;
        for a in &transforms[c] {
            sa_w += world_box(&root[c], a).surface_area() as f64;
        }
        let p_hit = (sa_w / transforms[c].len().max(1) as f64 / s_scene).min(1.0);
        let sa_root = (root[c].surface_area() as f64).max(1e-30);
        cost +=
            p_hit * (C_ENTER + C_STEP * (n[c] as f64 + 1.0).log2() + C_TRI * fuzzy_sa[c] / sa_root);
    }
    cost
}

/// The world box of the rest-space box `b` under `a`: the bounds of its 8 transformed corners,
/// rounded outwards.
pub(crate) fn world_box(b: &Aabb, a: &Affine64) -> Aabb {
    if !b.is_valid() {
        return Aabb::EMPTY;
    }
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    for i in 0..8 {
        let p = DVec3::new(
            if i & 1 == 0 { b.min.x } else { b.max.x } as f64,
            if i & 2 == 0 { b.min.y } else { b.max.y } as f64,
            if i & 4 == 0 { b.min.z } else { b.max.z } as f64,
        );
        let w = a.apply(p);
        lo = lo.min(w);
        hi = hi.max(w);
    }
    round_out(lo, hi)
}

/// Inverses of every transform; a transform without a usable inverse never reaches here (the fit
/// falls back to translation, which always inverts), but the identity stands in if it did.
pub(crate) fn inverses(transforms: &[Vec<Affine64>]) -> Vec<Vec<Affine64>> {
    transforms
        .iter()
        .map(|v| {
            v.iter()
                .map(|a| a.inverse().unwrap_or(Affine64::IDENTITY))
                .collect()
        })
        .collect()
}

/// Decomposes the motion of `tris` over `samples` (positions at every sampled frame; frame 0 is
/// the rest pose).
pub(crate) fn decompose(
    samples: &[Vec<Vec3A>],
    tris: &[[u32; 3]],
    p: &ClusterParams,
) -> Decomposition {
    let nt = tris.len();
    let nf = samples.len();
    // Clustering frames: evenly spread, always including the rest pose and the last frame.
    let cf = p.cluster_frames.clamp(1, nf.max(1));
    let mut cframes: Vec<usize> = (0..cf)
        .map(|i| if cf == 1 { 0 } else { i * (nf - 1) / (cf - 1) })
        .collect();
    cframes.dedup();
    let mids = Mids {
        mids: cframes
            .iter()
            .map(|&f| tris.iter().map(|&t| mid(&samples[f], t)).collect())
            .collect(),
    };
    let mut diag_box = Aabb::EMPTY;
    for s in samples {
        for q in s.iter().filter(|q| q.is_finite()) {
            diag_box = diag_box.grow(*q);
        }
    }
    let diag = if diag_box.is_valid() {
        (diag_box.extent().length() as f64).max(1e-30)
    } else {
        1.0
    };
    let all_frames: Vec<usize> = (0..nf).collect();
    let adj = VertexTris::new(tris, samples.first().map_or(0, |s| s.len()));
    let evaluate = |cluster_of: &[u32], k: usize| {
        let (tf, _) = fit_all(samples, tris, cluster_of, k, &all_frames);
        let inv = inverses(&tf);
        let boxes = spacetime_boxes(samples, tris, cluster_of, &inv);
        two_level_cost(samples, tris, cluster_of, &tf, &boxes)
    };

    let mut history = Vec::new();
    if let Some((cluster_of, k, step)) =
        rigid_components(&adj, tris, samples, &mids, &cframes, diag, p)
    {
        history.push(step);
        let (transforms, translation_fallbacks) =
            fit_all(samples, tris, &cluster_of, k, &all_frames);
        return Decomposition {
            cluster_of,
            transforms,
            translation_fallbacks,
            history,
        };
    }
    let mut cluster_of = vec![0u32; nt];
    let mut k = usize::from(nt > 0);
    let mut best = (f64::INFINITY, cluster_of.clone(), k);
    let mut since_best = 0;
    let mut best_res = f64::INFINITY;
    loop {
        // Lloyd iterations at k clusters.
        let mut res = Vec::new();
        for it in 0..p.lloyd_iterations.max(1) {
            let (fits, _) = fit_all(samples, tris, &cluster_of, k, &cframes);
            let cents = centroids(&mids, &cluster_of, k);
            let (r, changed) = assign(&mids, &fits, &cents, p.spatial_weight, &mut cluster_of);
            k = compact(&mut cluster_of, k);
            res = r;
            if !changed && it > 0 {
                break;
            }
        }
        let max_res = res.iter().map(|r| r.1).fold(0.0, f64::max) / diag;
        let cost = if nt == 0 || !(p.select_lowest_cost || p.record_cost) {
            f64::NAN
        } else {
            evaluate(&cluster_of, k)
        };
        history.push(GrowthStep {
            clusters: k,
            mean_residual: res.iter().map(|r| r.1).sum::<f64>() / (nt.max(1) as f64 * diag),
            max_residual: max_res,
            cost,
        });
        if cost < best.0 || !p.select_lowest_cost {
            best = (cost, cluster_of.clone(), k);
        }
        let mean_res = res.iter().map(|r| r.1).sum::<f64>() / (nt.max(1) as f64 * diag);
        if mean_res < best_res * (1.0 - p.min_improvement) {
            best_res = mean_res;
            since_best = 0;
        } else {
            since_best += 1;
        }
        if max_res <= p.residual_tol {
            // The motion is captured: keep this clustering whatever the estimate says.
            best = (cost, cluster_of.clone(), k);
            break;
        }
        if nt == 0 || k >= p.max_clusters || since_best >= p.patience {
            break;
        }
        // Insert a cluster at the worst triangle and its nearest rest-pose neighbours.
        let Some((worst, _)) = res
            .iter()
            .enumerate()
            .max_by(|a, b| a.1 .0.total_cmp(&b.1 .0))
        else {
            break;
        };
        for t in seed_patch(&adj, tris, worst, p.seed_size.max(1)) {
            cluster_of[t] = k as u32;
        }
        k += 1;
    }
    let (_, cluster_of, k) = best;
    let (transforms, translation_fallbacks) = fit_all(samples, tris, &cluster_of, k, &all_frames);
    Decomposition {
        cluster_of,
        transforms,
        translation_fallbacks,
        history,
    }
}
