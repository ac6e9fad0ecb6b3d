//! What `--accel auto` builds for a scene: a partition of its meshes by motion class into parts,
//! each with a bottom-level kind, or the flat per-frame grid when a partition does not pay.
//!
//! The rule (measured with `dynray bench`, figures in README's `--accel auto` section):
//! * static meshes (the loader's class, [`MotionKind::Static`]) form one part with an SAH
//!   kd-tree at full quality built once before the first frame;
//! * the moving meshes (rigid, skinned, morph, per-vertex) form parts by clusters of
//!   overlapping animation bounds, each with the 16×16 coherent grid rebuilt per frame over its
//!   triangles only (one grid over moving objects spread over a large stage is mostly empty
//!   cells; a grid per cluster adapts to each);
//! * the partition is used when the static part holds at least [`MIN_STATIC_TRIANGLES`]
//!   triangles and at least [`MIN_STATIC_SHARE`] of the scene; otherwise a second structure to
//!   trace costs more than the rebuild it saves and `auto` is the flat `grid-cgt`.

use super::bottom::BottomKind;
use crate::math::Aabb;
use crate::scene::{MotionKind, Scene};
use std::fmt::Write as _;

/// Fewest static triangles for which the static part pays.
pub const MIN_STATIC_TRIANGLES: usize = 4096;
/// Smallest share of the scene's triangles in the static part for which the partition pays.
pub const MIN_STATIC_SHARE: f64 = 0.25;

/// One part of a plan.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanPart {
    /// `static` or `moving`.
    pub label: &'static str,
    /// The scene's meshes in the part (increasing).
    pub meshes: Vec<usize>,
    /// Triangles in the part.
    pub triangles: usize,
    /// Its bottom-level structure.
    pub bottom: BottomKind,
    /// True when the part is rebuilt every frame.
    pub per_frame: bool,
}

/// The plan `auto` follows for a scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// The parts; one `moving` part over every mesh means the flat per-frame grid.
    pub parts: Vec<PlanPart>,
    /// Triangles per motion class (meshes, triangles), as [`Scene::motion_counts`].
    pub counts: Vec<(MotionKind, usize, usize)>,
    /// Why the plan is what it is.
    pub reason: String,
}

impl Plan {
    /// The plan for `scene` by the rule in the module docs.
    pub fn for_scene(scene: &Scene) -> Plan {
        let split = Plan::split(scene);
        let nf: usize = split
            .parts
            .iter()
            .filter(|p| !p.per_frame)
            .map(|p| p.triangles)
            .sum();
        let share = nf as f64 / scene.triangle_count().max(1) as f64;
        if nf >= MIN_STATIC_TRIANGLES && share >= MIN_STATIC_SHARE {
            return split;
        }
        Plan {
            parts: vec![PlanPart {
                label: "moving",
                meshes: (0..scene.meshes.len()).collect(),
                triangles: scene.triangle_count(),
                bottom: BottomKind::GridCgt,
                per_frame: true,
            }],
            counts: split.counts,
            reason: format!(
                "flat grid-cgt: {nf} static triangles ({:.0} %), a static part needs at least \
                 {MIN_STATIC_TRIANGLES} and {:.0} %",
                share * 100.0,
                MIN_STATIC_SHARE * 100.0
            ),
        }
    }

    /// The static / moving partition whatever the sizes (what [`Plan::for_scene`] picks when it
    /// pays; tests use it to exercise the two-level path on small scenes): one static part, and
    /// the moving meshes in clusters of overlapping animation bounds ([`moving_clusters`]), so
    /// each grid is compact and a tile skips the clusters its beam misses.
    pub fn split(scene: &Scene) -> Plan {
        let (mut fixed, mut moving) = (Vec::new(), Vec::new());
        let mut nf = 0usize;
        for (m, mesh) in scene.meshes.iter().enumerate() {
            if scene.mesh_motion(m).kind.moves() {
                moving.push(m);
            } else {
                fixed.push(m);
                nf += mesh.tris.len();
            }
        }
        let nm = scene.triangle_count() - nf;
        let share = nf as f64 / scene.triangle_count().max(1) as f64;
        let mut parts = Vec::new();
        if !fixed.is_empty() {
            parts.push(PlanPart {
                label: "static",
                meshes: fixed,
                triangles: nf,
                bottom: BottomKind::KdFull,
                per_frame: false,
            });
        }
        for meshes in moving_clusters(scene, &moving) {
            let rigid = meshes
                .iter()
                .all(|&m| scene.mesh_motion(m).kind == MotionKind::Rigid);
            parts.push(PlanPart {
                label: if rigid { "rigid" } else { "moving" },
                triangles: meshes.iter().map(|&m| scene.meshes[m].tris.len()).sum(),
                meshes,
                bottom: BottomKind::GridCgt,
                per_frame: true,
            });
        }
        let clusters = parts.iter().filter(|p| p.per_frame).count();
        Plan {
            parts,
            counts: scene.motion_counts(),
            reason: format!(
                "two-level: {nf} static triangles ({:.0} %) built once, {nm} moving rebuilt \
                 per frame in {clusters} clusters",
                share * 100.0
            ),
        }
    }

    /// True when the plan is the flat per-frame grid over the whole scene.
    pub fn is_flat(&self) -> bool {
        self.parts.len() == 1 && self.parts[0].per_frame
    }

    /// Triangles rebuilt every frame.
    pub fn moving_triangles(&self) -> usize {
        self.parts
            .iter()
            .filter(|p| p.per_frame)
            .map(|p| p.triangles)
            .sum()
    }

    /// The plan as `dynray info` prints it.
    pub fn describe(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "auto plan   {}", self.reason);
        for p in &self.parts {
            let _ = writeln!(
                s,
                "  {:<8} {:>5} meshes {:>9} triangles  {}",
                p.label,
                p.meshes.len(),
                p.triangles,
                p.bottom.name()
            );
        }
        s
    }
}

/// Times at which mesh bounds are sampled for clustering.
const CLUSTER_SAMPLES: u32 = 9;

/// The moving meshes grouped by overlapping bounds over the animation (sampled at
/// [`CLUSTER_SAMPLES`] times; a connected component of the overlap graph is one cluster, e.g.
/// one character or one vehicle), each cluster's meshes increasing, clusters ordered by their
/// first mesh. Grouping only decides speed: every cluster's bounds are recomputed per frame.
pub(crate) fn moving_clusters(scene: &Scene, moving: &[usize]) -> Vec<Vec<usize>> {
    if moving.is_empty() {
        return Vec::new();
    }
    let mut boxes = vec![Aabb::EMPTY; moving.len()];
    let mut f = scene.frame();
    let (t0, t1) = scene.time_range;
    for i in 0..CLUSTER_SAMPLES {
        let t = t0 + (t1 - t0) * i as f32 / (CLUSTER_SAMPLES - 1) as f32;
        scene.evaluate(t, &mut f);
        for (b, &m) in boxes.iter_mut().zip(moving) {
            let v = &scene.meshes[m].verts;
            let pts = f
                .positions
                .get(v.start as usize..v.end as usize)
                .unwrap_or(&[]);
            for &p in pts.iter().filter(|p| p.is_finite()) {
                *b = b.union(Aabb::new(p, p));
            }
        }
    }
    // Union-find over overlapping boxes.
    let mut root: Vec<usize> = (0..moving.len()).collect();
    fn find(root: &mut [usize], mut i: usize) -> usize {
        while root[i] != i {
            root[i] = root[root[i]];
            i = root[i];
        }
        i
    }
    for i in 0..moving.len() {
        for j in i + 1..moving.len() {
            let (a, b) = (&boxes[i], &boxes[j]);
            let overlap = (0..3).all(|k| a.min[k] <= b.max[k] && b.min[k] <= a.max[k]);
            if overlap {
                let (ri, rj) = (find(&mut root, i), find(&mut root, j));
                root[ri.max(rj)] = ri.min(rj);
            }
        }
    }
    let mut clusters: Vec<Vec<usize>> = Vec::new();
    let mut slot = vec![usize::MAX; moving.len()];
    for (i, &m) in moving.iter().enumerate() {
        let r = find(&mut root, i);
        if slot[r] == usize::MAX {
            slot[r] = clusters.len();
            clusters.push(Vec::new());
        }
        clusters[slot[r]].push(m);
    }
    clusters
}
