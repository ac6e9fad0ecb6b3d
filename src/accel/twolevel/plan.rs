//! What `--accel auto` builds for a scene: a partition of its meshes by motion class into parts,
//! each with a bottom-level kind, or the flat per-frame grid when a partition does not pay.
//!
//! The rule (measured with `dynray bench`, figures in README's `--accel auto` section):
//! * static meshes (the loader's class, [`MotionKind::Static`]) form one part with an SAH
//!   kd-tree at full quality built once before the first frame;
//! * every moving mesh (rigid, skinned, morph, per-vertex) forms one part with the 16×16
//!   coherent grid rebuilt per frame over those triangles only;
//! * the partition is used when the static part holds at least [`MIN_STATIC_TRIANGLES`]
//!   triangles and at least [`MIN_STATIC_SHARE`] of the scene; otherwise a second structure to
//!   trace costs more than the rebuild it saves and `auto` is the flat `grid-cgt`.

use super::bottom::BottomKind;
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
    /// pays; tests use it to exercise the two-level path on small scenes). A part with no mesh
    /// is left out.
    pub fn split(scene: &Scene) -> Plan {
        let (mut fixed, mut moving) = (Vec::new(), Vec::new());
        let (mut nf, mut nm) = (0usize, 0usize);
        for (m, mesh) in scene.meshes.iter().enumerate() {
            if scene.mesh_motion(m).kind.moves() {
                moving.push(m);
                nm += mesh.tris.len();
            } else {
                fixed.push(m);
                nf += mesh.tris.len();
            }
        }
        let share = nf as f64 / (nf + nm).max(1) as f64;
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
        if !moving.is_empty() {
            parts.push(PlanPart {
                label: "moving",
                meshes: moving,
                triangles: nm,
                bottom: BottomKind::GridCgt,
                per_frame: true,
            });
        }
        Plan {
            parts,
            counts: scene.motion_counts(),
            reason: format!(
                "two-level: {nf} static triangles ({:.0} %) built once, {nm} moving rebuilt \
                 per frame",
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
