//! A two-level scene for `--accel auto`: the scene's meshes split by motion class into parts,
//! each with its own bottom-level structure, under a small top level rebuilt every frame (the
//! parts' bounds and the instances' boxes, culled per 8×8-ray packet of a tile by the packet's
//! interval bounds, then per 16-ray chunk). A tile's packets carry each ray's closest hit
//! through every BVH of the scene, static, deforming and placed (`bvh/placed_packet.rs`,
//! `docs/instances.md`); parts of another bottom kind are traced per 16×16 block.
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
use crate::accel::bvh::{packet_rects, BoxGroups, TilePacket};
use crate::error::{Error, Result};
use crate::math::{Hit, Ray};
use crate::scene::{Frame, Scene};
use crate::simd::Frustum;
use bottom::Bottom;
use instance::Instances;
use part::Part;
use std::sync::atomic::{AtomicU64, Ordering};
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
    origins: Vec<instance::BlockOrigin>,
    inst_groups: BoxGroups,
    part_groups: BoxGroups,
    packet_parts: Vec<usize>,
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
    /// `auto`'s flat tree, built with the split and kept until the first traced frame decides
    /// ([`Plan::flat_above_rays`]): refitted and used from then on, or dropped.
    standby: Option<Bottom>,
    /// Rays traced since the last update while a decision is pending.
    rays: AtomicU64,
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
            let mut part = Part::new(scene, &p.meshes, &flat, Bottom::new(p.bottom))?;
            if p.per_frame {
                per_frame.push((i, p.label == "rigid"));
            } else {
                part.update()?;
            }
            parts.push(part);
        }
        // Built here, untimed like the parts built once: leaving the split then costs one
        // refit, the flat tree's usual update.
        let standby = match plan.flat_above_rays {
            Some(_) => {
                let mut b = Bottom::new(BottomKind::Bvh);
                b.update(&flat)?;
                Some(b)
            }
            None => None,
        };
        Ok(TwoLevel {
            flat: None,
            parts,
            instances,
            per_frame,
            triangle_count: scene.triangle_count(),
            split,
            plan: Some(plan.clone()),
            standby,
            rays: AtomicU64::new(0),
        })
    }

    /// `auto`'s decision after its first traced frame: the flat tree when that frame traced
    /// more rays than [`Plan::flat_above_rays`] (the parts and instances are dropped), else
    /// the split for good.
    fn decide(&mut self) {
        let traced = *self.rays.get_mut();
        let limit = self.plan.as_ref().and_then(|p| p.flat_above_rays);
        let (Some(limit), true) = (limit, traced > 0) else {
            return;
        };
        let standby = self.standby.take();
        if traced > limit {
            self.flat = standby;
            self.parts.clear();
            self.instances = None;
            self.per_frame.clear();
            self.split.moving_triangles = self.triangle_count;
            self.split.rigid_triangles = 0;
        }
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
        if self.standby.is_some() {
            self.decide();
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
        if self.standby.is_some() {
            self.rays.fetch_add(n as u64, Ordering::Relaxed);
        }
        out[..n].fill(None);
        let w = tile.width.max(1);
        let h = (n as u32) / w;
        let rows = TileRays {
            dirs: &tile.dirs[..(w * h) as usize],
            ..*tile
        };
        self.trace_packets(frame, &rows, &mut out[..n], s);
        if self.parts.iter().any(|p| p.bvh().is_none()) {
            for by in (0..h).step_by(BLOCK as usize) {
                for bx in (0..w).step_by(BLOCK as usize) {
                    let rect = (bx, by, BLOCK.min(w - bx), BLOCK.min(h - by));
                    self.trace_block(&self.parts, tile, rect, out, s);
                }
            }
        }
        let rest = &self.parts[..];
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
    /// The rays of the tile's whole rows through every part with a BVH bottom level and every
    /// rigid instance, by packets of 16-ray chunks that carry each ray's closest hit from one
    /// tree to the next (`bvh/placed_packet.rs`): parts and instances culled four at a time by
    /// the packet's bounds; hits accepted by the tie rule on flat triangle ids, so the order of
    /// the trees changes nothing but the work (the static part goes first: its hits cut the
    /// others' range).
    fn trace_packets(
        &self,
        frame: &Frame,
        tile: &TileRays,
        out: &mut [Option<Hit>],
        s: &mut TwoLevelScratch,
    ) {
        let mut ids = std::mem::take(&mut s.packet_parts);
        ids.clear();
        ids.extend(
            (0..self.parts.len())
                .filter(|&i| self.parts[i].triangles > 0 && self.parts[i].bvh().is_some()),
        );
        let mut pg = std::mem::take(&mut s.part_groups);
        pg.set(tile.origin, ids.iter().map(|&i| self.parts[i].bounds));
        let mut ig = std::mem::take(&mut s.inst_groups);
        let mut origins = std::mem::take(&mut s.origins);
        if let Some(inst) = &self.instances {
            inst.prepare(tile.origin, &mut origins, &mut ig);
        }
        let mut pk = TilePacket::new();
        for rect in packet_rects(tile) {
            pk.fill(tile, rect, out);
            for g in 0..pg.len() {
                let mut met = pk.cull(&pg, g);
                while met != 0 {
                    let j = 4 * g + met.trailing_zeros() as usize;
                    met &= met - 1;
                    if let Some(p) = ids.get(j).map(|&i| &self.parts[i]) {
                        if let Some(b) = p.bvh() {
                            b.trace_part(frame, &mut pk, &p.tri_ids, &mut s.kd);
                        }
                    }
                }
            }
            if let Some(inst) = &self.instances {
                inst.trace_packet(frame, tile, &mut pk, (&origins, &ig), &mut s.kd);
            }
            pk.write(frame, out);
        }
        s.packet_parts = ids;
        s.part_groups = pg;
        s.inst_groups = ig;
        s.origins = origins;
    }

    /// The rays of block `(x0, y0, bw, bh)` of `tile` through the parts without a BVH bottom
    /// level (packets do the others): each part
    /// whose bounds the block's frustum meets is traced with the block's range cut to the
    /// farthest hit so far, and its hits merged into `out`.
    fn trace_block(
        &self,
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
        for p in parts.iter().filter(|p| p.bvh().is_none()) {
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
