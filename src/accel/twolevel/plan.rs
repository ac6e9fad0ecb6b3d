//! What `--accel auto` builds for a scene: the two-level split ([`Plan::split`]) when enough of
//! the scene does not deform, else the flat `bvh`.
//!
//! The rule (measured by instruction counts, callgrind over the bench's trace with 1 thread, as
//! the wall clock on the shared machine was too noisy to rank rows; figures and the wall-clock
//! runs in README's `--accel auto` section and `docs/instances.md`):
//! * a scene whose static and instanced rigid triangles number at least [`MIN_KEPT_TRIANGLES`]
//!   and [`MIN_KEPT_SHARE`] of its triangles (a stage, a city) gets the split: static meshes in one `bvh` built once, rigid meshes as instances
//!   of object-space `bvh`s built once per shape and placed by transform, deforming meshes in
//!   clusters of overlapping animation bounds, each a `bvh` refitted per frame. Its update is
//!   proportional to the deforming triangles, and since a tile's 16-ray chunks carry each ray's
//!   closest hit through every tree (`bvh/placed_packet.rs`) its trace is within a few tens of
//!   per cent of the flat `bvh`'s (composite_stage 256², callgrind: 116.5M against 97.9M
//!   instructions; it was 447.4M with instances traced ray by ray);
//! * the split saves update time per frame and costs trace time per ray, so `auto`'s plan
//!   carries a ray count ([`Plan::flat_above_rays`], [`FLAT_RAYS_PER_KEPT_TRIANGLE`] per static
//!   or rigid triangle): a first traced frame with more rays makes the structure refit a flat
//!   `bvh` (built beside the split, before frame 0) from the next frame on (composite_stage
//!   512², callgrind, 1 thread, trace instructions per frame: 106.6M flat against 126.8M split);
//!   a scene where nothing moves gets the flat `bvh` (its refit is skipped on an unchanged
//!   frame, so the split would only add trace);
//! * every other scene gets the flat `bvh`, refitted per frame. On the smaller mixed scenes
//!   (CesiumMilkTruck, BoxAnimated, MoveThemAll) the split saves a refit of a few thousand
//!   triangles (under 0.1 ms) and its trace costs 14–35 % more instructions than the flat tree's
//!   (callgrind, 256², 2 frames: the truck 61.8M against 54.0M, BoxAnimated 51.7M against
//!   44.8M, MoveThemAll 42.4M against 31.4M), while `grid-cgt` costs 42–79 % more (82.9M, 80.4M,
//!   44.5M). On fully deforming scenes the flat `bvh` with its 16-ray chunk kernels now also
//!   traces with fewer instructions than `grid-cgt`, which the earlier rule picked there (the
//!   horse: 64.5M against 90.6M at 256², 2 frames; 405.4M against 476.2M at 1024², 1 frame),
//!   and refits in less time than the grid rebuilds (0.6 against 1.2–4.3 ms).

use super::bottom::BottomKind;
use crate::math::Aabb;
use crate::scene::{MotionKind, Scene};
use std::fmt::Write as _;

/// Smallest share of the scene's triangles, static or instanced rigid, for which `auto` takes
/// the two-level split.
pub(crate) const MIN_KEPT_SHARE: f64 = 0.25;
/// Fewest static or instanced rigid triangles for which the split's smaller update pays for
/// its dearer trace.
pub(crate) const MIN_KEPT_TRIANGLES: usize = 16_384;
/// Rays per frame, per static or instanced rigid triangle, above which the split's dearer
/// trace costs more than its update saves, so `auto` goes flat after its first traced frame
/// ([`Plan::flat_above_rays`]). Measured on composite_stage (88.6K such triangles of 135K; the
/// README's suite, 2 threads): the split saves 0.9 ms of update at 256² and 1.4 ms at 1024²
/// and costs 11.4 and 8.1 ns of trace per ray, a break-even of 79K and 173K rays, 0.9 and 2.0
/// per kept triangle; the lower end is taken.
pub(crate) const FLAT_RAYS_PER_KEPT_TRIANGLE: f64 = 1.0;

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
    /// `auto`'s split only: when a frame traces more rays than this, the structure leaves the
    /// split for the flat `bvh` (refitted per frame) from the next update on, as the split's
    /// trace then costs more than its update saves (one ray per static or rigid triangle,
    /// measured on composite_stage: the module docs of `twolevel/plan.rs`).
    pub flat_above_rays: Option<u64>,
}

impl Plan {
    /// The plan for `scene` by the rule in the module docs.
    pub fn for_scene(scene: &Scene) -> Plan {
        let split = Plan::split(scene);
        let n = scene.triangle_count();
        let kept = n - split.moving_triangles();
        let share = kept as f64 / n.max(1) as f64;
        // Nothing moves: the flat tree skips the refit of an unchanged frame, so the split
        // would only add its trace.
        let still = split.moving_triangles() == 0 && split.instanced_triangles() == 0;
        if !still && kept >= MIN_KEPT_TRIANGLES && share >= MIN_KEPT_SHARE {
            let rays = (kept as f64 * FLAT_RAYS_PER_KEPT_TRIANGLE) as u64;
            return Plan {
                reason: format!(
                    "{} ({kept} triangles, {:.0} %, not deformed: at least {MIN_KEPT_TRIANGLES} \
                     and {:.0} %); flat bvh from the second frame if a frame traces more than \
                     {rays} rays",
                    split.reason,
                    share * 100.0,
                    MIN_KEPT_SHARE * 100.0
                ),
                flat_above_rays: Some(rays),
                ..split
            };
        }
        let reason = if still {
            "flat bvh (refitted per frame, skipped while nothing moves): no mesh moves".to_string()
        } else {
            format!(
                "flat bvh (refitted per frame): {kept} triangles ({:.0} %) not deformed, below \
                 {MIN_KEPT_TRIANGLES} or {:.0} %",
                share * 100.0,
                MIN_KEPT_SHARE * 100.0
            )
        };
        let bottom = BottomKind::Bvh;
        Plan {
            parts: vec![PlanPart {
                label: "moving",
                meshes: (0..scene.meshes().len()).collect(),
                triangles: n,
                bottom,
                per_frame: true,
            }],
            counts: split.counts,
            reason,
            flat_above_rays: None,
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
            flat_above_rays: None,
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
