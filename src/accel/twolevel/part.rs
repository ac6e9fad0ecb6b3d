//! One part of a two-level scene: a subset of the flat scene's meshes with its own compact
//! [`Frame`] (the part's triangles re-indexed onto a copy of the vertices they use, in flat
//! order) and a bottom-level structure over it.
//!
//! Exactness: the part's frame holds bit-identical copies of the flat frame's world-space
//! vertices and the same ray is traced, so every triangle test computes what the flat structure
//! (and the reference) computes. Part triangles keep the flat order, so the map back to flat ids
//! is increasing and the tie rule (smaller `t`, then smaller triangle id) decides the same way
//! inside a part as in the flat scene; across parts the hits are merged with
//! [`Hit::closer_than`] on flat ids.

use super::bottom::Bottom;
use super::TwoLevelScratch;
use crate::accel::{TileRays, UpdateStats};
use crate::error::Result;
use crate::math::{Aabb, Hit, Ray};
use crate::scene::hit_filter::HitFilter;
use crate::scene::{Frame, MeshRange, Scene};
use glam::Vec3A;
use std::ops::Range;

/// A subset of the scene's meshes with its own frame and bottom level.
pub(crate) struct Part {
    /// The part's geometry: positions of the vertices its triangles use, in flat vertex order.
    pub frame: Frame,
    /// Flat triangle id of each of the part's triangles (increasing).
    pub tri_ids: Vec<u32>,
    /// Flat vertex ranges copied, in order, into `frame.positions` by [`Part::copy_vertices`].
    vert_runs: Vec<Range<u32>>,
    /// Bounds of the part's finite vertices at the last update.
    pub bounds: Aabb,
    pub bottom: Bottom,
    /// Triangles of the part.
    pub triangles: usize,
}

impl Part {
    /// The part of the scene's meshes `meshes` (increasing mesh indices), positions from
    /// `flat`.
    pub(crate) fn new(
        scene: &Scene,
        meshes: &[usize],
        flat: &Frame,
        bottom: Bottom,
    ) -> Result<Part> {
        let mut tri_ids = Vec::new();
        let mut mesh_of = Vec::new();
        for &m in meshes {
            let r = &scene.meshes()[m].tris;
            mesh_of.push(MeshRange {
                first_tri: tri_ids.len() as u32,
                mesh: m as u32,
            });
            tri_ids.extend(r.clone());
        }
        // The vertices used, sorted and unique, as runs of consecutive flat indices.
        let mut used: Vec<u32> = tri_ids
            .iter()
            .flat_map(|&t| scene.triangles()[t as usize])
            .collect();
        used.sort_unstable();
        used.dedup();
        let mut vert_runs: Vec<Range<u32>> = Vec::new();
        for &v in &used {
            match vert_runs.last_mut() {
                Some(r) if r.end == v => r.end += 1,
                _ => vert_runs.push(v..v + 1),
            }
        }
        let local = |v: u32| used.partition_point(|&u| u < v) as u32;
        let triangles: Vec<[u32; 3]> = tri_ids
            .iter()
            .map(|&t| scene.triangles()[t as usize].map(local))
            .collect();
        let n = triangles.len();
        let positions = vec![Vec3A::ZERO; used.len()];
        let mut part = Part {
            frame: {
                let mut f = Frame::new(flat.time(), positions, triangles.into(), mesh_of.into())?;
                f.hit_filter = HitFilter::of_scene(scene).and_then(|h| h.subset(&tri_ids));
                f
            },
            tri_ids,
            vert_runs,
            bounds: Aabb::EMPTY,
            bottom,
            triangles: n,
        };
        part.copy_vertices(flat)?;
        Ok(part)
    }

    /// Copies the part's vertices from the flat frame (no allocation) and recomputes its bounds;
    /// an error when `flat` lacks some of them (a frame of another scene).
    pub(crate) fn copy_vertices(&mut self, flat: &Frame) -> Result<()> {
        let src = flat.positions();
        let runs = self.vert_runs.iter();
        let run = |r: &Range<u32>| src.get(r.start as usize..r.end as usize).unwrap_or(&[]);
        self.frame
            .refill(flat.time(), runs.flat_map(run).copied())?;
        let (mut lo, mut hi) = (Vec3A::INFINITY, Vec3A::NEG_INFINITY);
        for &p in self.frame.positions().iter().filter(|p| p.is_finite()) {
            lo = lo.min(p);
            hi = hi.max(p);
        }
        self.bounds = Aabb::new(lo, hi);
        Ok(())
    }

    /// The bottom level's tree when it is a BVH (traced by packets with the instances).
    pub(crate) fn bvh(&self) -> Option<&crate::accel::Bvh> {
        match &self.bottom {
            Bottom::Bvh(b) => Some(&b.bvh),
            _ => None,
        }
    }

    /// Rebuilds or refits the bottom level over the part's current frame.
    pub(crate) fn update(&mut self) -> Result<UpdateStats> {
        self.bottom.update(&self.frame)
    }

    /// The closest hit of `ray` in this part, with flat triangle ids.
    #[inline]
    pub(crate) fn intersect(&self, ray: &Ray, s: &mut TwoLevelScratch) -> Option<Hit> {
        let mut h = self.bottom.intersect(&self.frame, ray, s)?;
        h.tri = self.tri_ids[h.tri as usize];
        Some(h)
    }

    /// Closest hits of a tile in this part, with flat triangle ids.
    pub(crate) fn trace_tile(
        &self,
        tile: &TileRays,
        out: &mut [Option<Hit>],
        s: &mut TwoLevelScratch,
    ) {
        self.bottom.trace_tile(&self.frame, tile, out, s);
        for h in out.iter_mut().flatten() {
            h.tri = self.tri_ids[h.tri as usize];
        }
    }
}
