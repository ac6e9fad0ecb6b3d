//! What `--accel auto` builds for a scene: one flat structure chosen by how the scene moves and
//! how large and uneven it is, or (with [`Plan::split`]) a partition of its meshes by motion class
//! into parts, each with a bottom-level kind.
//!
//! The rule (measured with the real-scene suite, `dynray bench --suite benches/real-scenes.txt`;
//! figures in README's `--accel auto` section):
//! * a scene with a large static part (at least [`MIN_STATIC_TRIANGLES`] static triangles and
//!   [`MIN_STATIC_SHARE`] of the scene: a stage, a city, a scanned prop) or with at least
//!   [`LARGE_SCENE`] triangles gets the flat `bvh`, refitted per frame: its refit touches every
//!   triangle but costs less than a grid rebuild, and it traces uneven scenes (a 200 m ground
//!   under metre-sized characters) far faster than a uniform grid (composite_stage 1024²: frame
//!   41.6 ms against `grid-cgt`'s 69.6 and the split's 71.4);
//! * every other scene (characters, evenly spread deforming scenes) gets the flat `grid-cgt`,
//!   which traces many coherent rays per triangle best (the horse 1024²: 14.2 ms against the
//!   BVH's 18.6);
//! * the split ([`Plan::split`], the `two-level` row: static meshes in one `bvh` built once,
//!   rigid meshes as instances of object-space `bvh`s built once per shape and placed by
//!   transform, deforming meshes in clusters of overlapping animation bounds, each a `bvh`
//!   refitted per frame) is kept as a tested alternative but not chosen. Its update is
//!   proportional to the deforming triangles (composite_stage: 3.5–4.9 ms for 46K deforming
//!   triangles, 8.7K rigid placed in 0.3 ms, against the flat `bvh`'s 14–15 ms refit of 135K and
//!   Embree refit's 14–19 ms), but its trace loses 2–5× (stage 256²: 90 ms against the flat
//!   `bvh`'s 36; the milk truck, BoxAnimated, MoveThemAll: 29–40 ms against 6–24): the rigid
//!   instances are traced ray by ray (the object-space cull and the world-space test need two
//!   rays, which the packet traversal does not take) and each extra part costs a frustum and a
//!   merge per block. Figures: `docs/experiments.md#twolevel-instances`.

use super::bottom::BottomKind;
use crate::math::Aabb;
use crate::scene::{MotionKind, Scene};
use std::fmt::Write as _;

/// Fewest static triangles for which the static part pays.
pub(crate) const MIN_STATIC_TRIANGLES: usize = 4096;
/// Smallest share of the scene's triangles in the static part for which the partition pays.
pub(crate) const MIN_STATIC_SHARE: f64 = 0.25;
/// Triangles from which a scene gets the flat `bvh` whatever its motion (the twister at 1M:
/// frame 26 / 63 ms at 256² / 1024² against `grid-cgt`'s 45 / 69).
pub(crate) const LARGE_SCENE: usize = 500_000;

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
        let large_static = nf >= MIN_STATIC_TRIANGLES && share >= MIN_STATIC_SHARE;
        let large = scene.triangle_count() >= LARGE_SCENE;
        let (bottom, reason) = if large_static || large {
            (
                BottomKind::Bvh,
                format!(
                    "flat bvh (refitted per frame): {nf} static triangles ({:.0} %){}",
                    share * 100.0,
                    if large {
                        format!(", at least {LARGE_SCENE} triangles")
                    } else {
                        String::new()
                    }
                ),
            )
        } else {
            (
                BottomKind::GridCgt,
                format!(
                    "flat grid-cgt: {nf} static triangles ({:.0} %), below {MIN_STATIC_TRIANGLES} \
                     and {:.0} %, and fewer than {LARGE_SCENE} triangles",
                    share * 100.0,
                    MIN_STATIC_SHARE * 100.0
                ),
            )
        };
        Plan {
            parts: vec![PlanPart {
                label: "moving",
                meshes: (0..scene.meshes().len()).collect(),
                triangles: scene.triangle_count(),
                bottom,
                per_frame: true,
            }],
            counts: split.counts,
            reason,
        }
    }

    /// The static / moving partition whatever the sizes (what [`Plan::for_scene`] picks when it
    /// pays; tests use it to exercise the two-level path on small scenes): one static part, and
    /// the moving meshes in clusters of overlapping animation bounds (`moving_clusters`), so
    /// each grid is compact and a tile skips the clusters its beam misses.
    pub fn split(scene: &Scene) -> Plan {
        let (mut fixed, mut moving) = (Vec::new(), Vec::new());
        let mut nf = 0usize;
        let mut rigid = Vec::new();
        for (m, mesh) in scene.meshes().iter().enumerate() {
            let kind = scene.mesh_motion(m).kind;
            if kind == MotionKind::Rigid && super::instance::instanceable(scene, m) {
                rigid.push(m);
            } else if kind.moves() {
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
                bottom: BottomKind::Bvh,
                per_frame: false,
            });
        }
        let nr: usize = rigid.iter().map(|&m| scene.meshes()[m].tris.len()).sum();
        if !rigid.is_empty() {
            parts.push(PlanPart {
                label: "rigid",
                meshes: rigid,
                triangles: nr,
                bottom: BottomKind::ObjectBvh,
                per_frame: false,
            });
        }
        for meshes in moving_clusters(scene, &moving) {
            let rigid = meshes
                .iter()
                .all(|&m| scene.mesh_motion(m).kind == MotionKind::Rigid);
            parts.push(PlanPart {
                label: if rigid { "rigid" } else { "moving" },
                triangles: meshes.iter().map(|&m| scene.meshes()[m].tris.len()).sum(),
                meshes,
                bottom: CLUSTER_BOTTOM,
                per_frame: true,
            });
        }
        let clusters = parts.iter().filter(|p| p.per_frame).count();
        Plan {
            parts,
            counts: scene.motion_counts(),
            reason: format!(
                "two-level: {nf} static triangles ({:.0} %) built once, {nr} rigid placed per \
                 frame by transform, {} deforming rebuilt per frame in {clusters} clusters",
                share * 100.0,
                nm - nr
            ),
        }
    }

    /// True when the plan is the flat per-frame grid over the whole scene.
    pub fn is_flat(&self) -> bool {
        self.parts.len() == 1 && self.parts[0].per_frame
    }

    /// Triangles of rigid instances (placed per frame by transform only).
    pub fn instanced_triangles(&self) -> usize {
        self.parts
            .iter()
            .filter(|p| p.bottom == BottomKind::ObjectBvh)
            .map(|p| p.triangles)
            .sum()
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
        self.describe_as("auto plan")
    }

    /// The plan under the title `title` (`dynray info` prints the split as `two-level`).
    pub fn describe_as(&self, title: &str) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "{title:<11} {}", self.reason);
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

/// The bottom level of a cluster of deforming meshes in [`Plan::split`].
const CLUSTER_BOTTOM: BottomKind = BottomKind::Bvh;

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
    let (t0, t1) = scene.time_range();
    for i in 0..CLUSTER_SAMPLES {
        let t = t0 + (t1 - t0) * i as f32 / (CLUSTER_SAMPLES - 1) as f32;
        scene.evaluate(t, &mut f);
        for (b, &m) in boxes.iter_mut().zip(moving) {
            let v = &scene.meshes()[m].verts;
            let pts = f
                .positions()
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
