//! The truth: brute force over every triangle with the watertight test carried out in f64
//! (Woop et al. 2013). Every structure is checked against it ray by ray. Degenerate triangles
//! ([`crate::geom::is_degenerate`]) are never hit.

use super::{Accel, Counters, UpdateStats};
use crate::error::Result;
use crate::geom::is_degenerate;
use crate::geom::watertight::{intersect_f64, RayPre64, TriHit64};
use crate::math::{Hit, Ray};
use crate::scene::hit_filter::accept_hit;
use crate::scene::Frame;

/// Brute-force f64 reference. Stateless: `update` does nothing.
#[derive(Clone, Copy, Debug, Default)]
pub struct Reference;

/// A reference hit with its distance in f64.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RefHit {
    /// The hit, its distance rounded to f32.
    pub hit: Hit,
    /// The distance in f64.
    pub t64: f64,
}

impl Reference {
    /// The closest hit in f64 (ties: smaller triangle index).
    pub fn intersect64(&self, frame: &Frame, ray: &Ray) -> Option<RefHit> {
        if !ray.is_valid() {
            return None;
        }
        let p = RayPre64::new(ray);
        let mut best: Option<(u32, TriHit64)> = None;
        for i in 0..frame.len() as u32 {
            let [a, b, c] = frame.tri(i);
            if is_degenerate(a, b, c) {
                continue;
            }
            if let Some(h) = intersect_f64(&p, a, b, c) {
                if !accept_hit(frame, i, [a, b, c], ray.origin, ray.dir) {
                    continue;
                }
                if best.is_none_or(|(_, bh)| h.t < bh.t) {
                    best = Some((i, h));
                }
            }
        }
        best.map(|(i, h)| Self::ref_hit(frame, i, h))
    }

    /// The reference hit of triangle `i` from its f64 test result (shared with the index).
    pub(crate) fn ref_hit(frame: &Frame, i: u32, h: TriHit64) -> RefHit {
        RefHit {
            hit: Hit {
                t: h.t as f32,
                tri: i,
                mesh: frame.mesh_of(i),
                u: h.b1 as f32,
                v: h.b2 as f32,
            },
            t64: h.t,
        }
    }

    /// All triangles hit by `ray` with their f64 distances, sorted by distance.
    pub fn all_hits(&self, frame: &Frame, ray: &Ray) -> Vec<(u32, f64)> {
        if !ray.is_valid() {
            return Vec::new();
        }
        let p = RayPre64::new(ray);
        let mut v: Vec<(u32, f64)> = (0..frame.len() as u32)
            .filter_map(|i| {
                let [a, b, c] = frame.tri(i);
                if is_degenerate(a, b, c) {
                    return None;
                }
                intersect_f64(&p, a, b, c)
                    .filter(|_| accept_hit(frame, i, [a, b, c], ray.origin, ray.dir))
                    .map(|h| (i, h.t))
            })
            .collect();
        v.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        v
    }
}

impl Accel for Reference {
    type Scratch = Counters;
    fn name(&self) -> String {
        "reference".into()
    }
    fn update(&mut self, _frame: &Frame) -> Result<UpdateStats> {
        Ok(UpdateStats::default())
    }
    fn intersect(&self, frame: &Frame, ray: &Ray, s: &mut Counters) -> Option<Hit> {
        crate::count!(s, rays += 1);
        crate::count!(s, tri_tests += frame.len());
        self.intersect64(frame, ray).map(|r| r.hit)
    }
}
