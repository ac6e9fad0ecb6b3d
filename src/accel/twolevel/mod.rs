//! A two-level scene for `--accel auto`: the scene's meshes split by motion class into parts,
//! each with its own bottom-level structure, under a small top level rebuilt every frame (the
//! parts' bounds, culled per 16×16 block of a tile by the block's frustum planes).
//!
//! * `plan.rs`: [`Plan`], which meshes go into which part and why (the measured rule);
//! * `bottom.rs`: [`BottomKind`] and the bottom-level enum (kd-tree built once, grid rebuilt
//!   per frame; one more variant plugs in another structure);
//! * `part.rs`: a part's compact frame and the map back to flat triangle ids;
//! * `instance.rs`: rigid instances over shared object-space trees, and their top level;
//! * this file: [`TwoLevel`] as an [`Accel`].
//!
//! Why this shape: static meshes never change, so a BVH is built once over their world
//! positions (no transform at all, so exact by construction) and costs nothing per frame; rigid
//! meshes (node animation only) get one object-space BVH per shape, built once and shared by
//! every instance drawing the shape, placed per frame by the instance's transform only
//! (`instance.rs`, `docs/instances.md`: the transformed ray only culls, triangles are tested in
//! world space); deforming triangles go into structures rebuilt or refitted per frame, one per
//! cluster of overlapping moving meshes, so the update is proportional to the deforming
//! triangles. The structure needs the scene before the first frame: [`TwoLevel::build`], called
//! by [`AccelKind::visit`](crate::accel::AccelKind::visit).
//!
//! Exactness: each part traces the flat scene's own world-space vertices (bit-identical
//! copies) with the unchanged ray, so a part's hits are those a flat structure finds among its
//! triangles; parts keep the flat triangle order, and hits of different parts are merged by
//! [`Hit::closer_than`] on flat ids. A later part is traced with its range cut to the next float
//! above the best `t` found so far, which keeps every hit that could win or tie.

mod bottom;
mod instance;
mod part;
mod plan;

pub use bottom::BottomKind;
pub use plan::Plan;

use super::{Accel, Counters, GridScratch, Scratch, TileRays, UpdateStats};
use crate::error::{Error, Result};
use crate::math::{Hit, Ray};
use crate::scene::{Frame, Scene};
use crate::simd::Frustum;
use bottom::Bottom;
use instance::Instances;
use part::Part;
use std::time::Instant;

/// Per-frame update time of a two-level structure, split by level (milliseconds).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UpdateSplit {
    /// Top level: copying the moving vertices into the parts and their bounds.
    pub top_ms: f64,
    /// Rigid instances: their transforms and world boxes (object-space trees are built once),
    /// plus rigid-only parts rebuilt per frame (rigid meshes that cannot be instanced).
    pub rigid_ms: f64,
    /// Bottom levels of parts with deforming (or mixed) meshes, rebuilt or refitted per frame.
    pub deforming_ms: f64,
    /// Triangles in parts rebuilt or refitted per frame.
    pub moving_triangles: usize,
    /// Triangles of rigid instances, placed per frame by their transform only.
    pub rigid_triangles: usize,
}

/// Per-thread state of a [`TwoLevel`]: each bottom level's scratch and a hit buffer.
#[derive(Debug, Default)]
pub struct TwoLevelScratch {
    kd: Counters,
    grid: GridScratch,
    counters: Counters,
    hits: Vec<Option<Hit>>,
    best: Vec<Option<Hit>>,
    dirs: Vec<glam::Vec3A>,
    live: Vec<(usize, instance::BlockOrigin)>,
}

impl Scratch for TwoLevelScratch {
    fn counters(&self) -> &Counters {
        &self.counters
    }
    fn counters_mut(&mut self) -> &mut Counters {
        &mut self.counters
    }
}

impl TwoLevelScratch {
    /// Moves the bottom levels' counters into the total.
    fn gather(&mut self) {
        #[cfg(feature = "stats")]
        {
            let k = std::mem::take(&mut self.kd);
            let g = std::mem::take(self.grid.counters_mut());
            self.counters.add(&k);
            self.counters.add(&g);
        }
    }
}

/// Parts of a scene, each with its bottom level (see the module docs).
#[derive(Default)]
pub struct TwoLevel {
    /// A flat plan: one bottom level over the caller's frame (no copy, no id map).
    flat: Option<Bottom>,
    parts: Vec<Part>,
    /// Rigid instances over object-space trees built once.
    instances: Option<Instances>,
    /// Indices of the parts rebuilt per frame, with true for rigid-only parts.
    per_frame: Vec<(usize, bool)>,
    triangle_count: usize,
    split: UpdateSplit,
    plan: Option<Plan>,
}

impl TwoLevel {
    /// Builds the parts of `plan` for `scene`; parts not rebuilt per frame are built here, once,
    /// from the scene at its start time.
    pub fn build(scene: &Scene, plan: &Plan) -> Result<TwoLevel> {
        let split = UpdateSplit {
            moving_triangles: plan.moving_triangles(),
            rigid_triangles: plan.instanced_triangles(),
            ..UpdateSplit::default()
        };
        if plan.is_flat() {
            return Ok(TwoLevel {
                flat: Some(Bottom::new(plan.parts[0].bottom)),
                triangle_count: scene.triangle_count(),
                split,
                plan: Some(plan.clone()),
                ..TwoLevel::default()
            });
        }
        let flat = scene.frame();
        let mut parts = Vec::new();
        let mut per_frame = Vec::new();
        let mut instances = None;
        for p in &plan.parts {
            if p.bottom == BottomKind::ObjectBvh {
                instances = Some(Instances::build(scene, &p.meshes)?);
                continue;
            }
            let i = parts.len();
            let mut part = Part::new(scene, &p.meshes, &flat, Bottom::new(p.bottom), p.per_frame)?;
            if p.per_frame {
                per_frame.push((i, p.label == "rigid"));
            } else {
                part.update()?;
            }
            parts.push(part);
        }
        Ok(TwoLevel {
            flat: None,
            parts,
            instances,
            per_frame,
            triangle_count: scene.triangle_count(),
            split,
            plan: Some(plan.clone()),
        })
    }

    /// The plan this structure was built from.
    pub fn plan(&self) -> Option<&Plan> {
        self.plan.as_ref()
    }

    /// Rigid instances and the object-space trees they share (`(0, 0)` without instances).
    pub fn instance_counts(&self) -> (usize, usize) {
        self.instances
            .as_ref()
            .map_or((0, 0), |i| (i.instance_count(), i.shape_count()))
    }
}

impl Accel for TwoLevel {
    type Scratch = TwoLevelScratch;

    fn name(&self) -> String {
        "two-level".into()
    }

    fn picked(&self) -> Option<String> {
        let flat = match self.flat.as_ref()? {
            Bottom::Kd(_) => "kdtree-frustum",
            Bottom::Grid(_) => "grid-cgt",
            Bottom::Bvh(_) => "bvh",
        };
        Some(flat.into())
    }

    fn update_split(&self) -> Option<UpdateSplit> {
        Some(self.split)
    }

    fn update(&mut self, frame: &Frame) -> Result<UpdateStats> {
        if self.plan.is_none() {
            return Err(Error::arg(
                "accel",
                "the two-level scene is partitioned from the scene's motion classes: use \
                 TwoLevel::build(scene, plan) (AccelKind::visit)",
            ));
        }
        if frame.len() != self.triangle_count {
            return Err(Error::arg(
                "frame",
                format!(
                    "frame has {} triangles, the two-level scene was built for {}",
                    frame.len(),
                    self.triangle_count
                ),
            ));
        }
        if let Some(b) = self.flat.as_mut() {
            let t0 = Instant::now();
            let st = b.update(frame)?;
            self.split.deforming_ms = t0.elapsed().as_secs_f64() * 1e3;
            return Ok(st);
        }
        let t0 = Instant::now();
        for &(i, _) in &self.per_frame {
            self.parts[i].copy_vertices(frame)?;
        }
        self.split.top_ms = t0.elapsed().as_secs_f64() * 1e3;
        self.split.deforming_ms = 0.0;
        let t1 = Instant::now();
        if let Some(inst) = self.instances.as_mut() {
            inst.update(frame)?;
        }
        self.split.rigid_ms = t1.elapsed().as_secs_f64() * 1e3;
        let mut st = UpdateStats::default();
        for &(i, rigid) in &self.per_frame {
            let t = Instant::now();
            let s = self.parts[i].update()?;
            let ms = t.elapsed().as_secs_f64() * 1e3;
            if rigid {
                self.split.rigid_ms += ms;
            } else {
                self.split.deforming_ms += ms;
            }
            st.nodes += s.nodes;
            st.refs += s.refs;
        }
        st.memory_bytes = self
            .parts
            .iter()
            .map(|p| p.frame.positions().len() * 16 + p.tri_ids.capacity() * 4)
            .sum();
        Ok(st)
    }

    fn intersect(&self, frame: &Frame, ray: &Ray, s: &mut TwoLevelScratch) -> Option<Hit> {
        if let Some(b) = &self.flat {
            let h = b.intersect(frame, ray, s);
            s.gather();
            return h;
        }
        let mut best: Option<Hit> = None;
        for p in &self.parts {
            let r = match best {
                Some(b) if ray.t_max > b.t => ray.with_range(ray.t_min, b.t.next_up()),
                _ => *ray,
            };
            if let Some(h) = p.intersect(&r, s) {
                if best.is_none_or(|b| h.closer_than(&b)) {
                    best = Some(h);
                }
            }
        }
        if let Some(inst) = &self.instances {
            inst.intersect(frame, ray, &mut best, &mut s.kd);
        }
        s.gather();
        best
    }

    fn trace_tile(
        &self,
        frame: &Frame,
        tile: &TileRays,
        out: &mut [Option<Hit>],
        s: &mut TwoLevelScratch,
    ) {
        if let Some(b) = &self.flat {
            b.trace_tile(frame, tile, out, s);
            s.gather();
            return;
        }
        let n = tile.dirs.len().min(out.len());
        out[..n].fill(None);
        let mut rest = &self.parts[..];
        if let Some((first, more)) = self.parts.split_first().filter(|(p, _)| !p.per_frame) {
            // The static part's kd-tree culls by its own frustum traversal.
            first.trace_tile(tile, &mut out[..n], s);
            rest = more;
        }
        let w = tile.width.max(1);
        let h = (n as u32) / w;
        for by in (0..h).step_by(BLOCK as usize) {
            for bx in (0..w).step_by(BLOCK as usize) {
                let rect = (bx, by, BLOCK.min(w - bx), BLOCK.min(h - by));
                self.trace_block(frame, rest, tile, rect, out, s);
            }
        }
        // A ragged last row (tiles are whole rows in practice): ray by ray.
        for (i, o) in out.iter_mut().enumerate().take(n).skip((w * h) as usize) {
            for p in rest {
                if let Some(hit) = p.intersect(&tile.ray(i), s) {
                    if o.is_none_or(|b| hit.closer_than(&b)) {
                        *o = Some(hit);
                    }
                }
            }
            if let Some(inst) = &self.instances {
                inst.intersect(frame, &tile.ray(i), o, &mut s.kd);
            }
        }
        s.gather();
    }
}

/// Side of the square blocks of a tile culled against each moving part.
const BLOCK: u32 = 16;

impl TwoLevel {
    /// The rays of block `(x0, y0, bw, bh)` of `tile` through the per-frame parts and the rigid
    /// instances: each part whose bounds the block's frustum meets is traced with the block's
    /// range cut to the farthest hit so far, and its hits merged into `out`; each instance
    /// whose widened world box the frustum meets, ray by ray.
    fn trace_block(
        &self,
        frame: &Frame,
        parts: &[Part],
        tile: &TileRays,
        (x0, y0, bw, bh): (u32, u32, u32, u32),
        out: &mut [Option<Hit>],
        s: &mut TwoLevelScratch,
    ) {
        let mut dirs = std::mem::take(&mut s.dirs);
        let mut best = std::mem::take(&mut s.best);
        let mut hits = std::mem::take(&mut s.hits);
        dirs.clear();
        best.clear();
        for y in y0..y0 + bh {
            let r = (y * tile.width + x0) as usize;
            dirs.extend_from_slice(&tile.dirs[r..r + bw as usize]);
            best.extend_from_slice(&out[r..r + bw as usize]);
        }
        let frustum = Frustum::from_rays(tile.origin, &dirs);
        let mut changed = false;
        if let Some(inst) = &self.instances {
            let block = TileRays {
                origin: tile.origin,
                dirs: &dirs,
                width: bw,
                t_max: tile.t_max,
            };
            let mut live = std::mem::take(&mut s.live);
            inst.trace_block(
                frame,
                &block,
                frustum.as_ref(),
                &mut best,
                &mut live,
                &mut s.kd,
            );
            s.live = live;
            changed = true;
        }
        for p in parts {
            if p.triangles == 0 || frustum.as_ref().is_some_and(|f| f.cull_box(&p.bounds)) {
                continue;
            }
            let far = best.iter().try_fold(0.0f32, |m, h| h.map(|h| m.max(h.t)));
            let t_max = far.map_or(tile.t_max, |f| tile.t_max.min(f.next_up()));
            let block = TileRays {
                origin: tile.origin,
                dirs: &dirs,
                width: bw,
                t_max,
            };
            hits.clear();
            hits.resize(dirs.len(), None);
            p.trace_tile(&block, &mut hits, s);
            for (o, h) in best.iter_mut().zip(&hits) {
                if let Some(h) = h {
                    if o.is_none_or(|b| h.closer_than(&b)) {
                        *o = Some(*h);
                        changed = true;
                    }
                }
            }
        }
        if changed {
            for (k, y) in (y0..y0 + bh).enumerate() {
                let r = (y * tile.width + x0) as usize;
                let b = k * bw as usize;
                out[r..r + bw as usize].copy_from_slice(&best[b..b + bw as usize]);
            }
        }
        s.dirs = dirs;
        s.best = best;
        s.hits = hits;
    }
}
