//! Brute force in f32: every ray against every triangle. The simplest correct structure and the
//! baseline of the criterion suite.

use super::{Accel, Counters, UpdateStats};
use crate::error::Result;
use crate::geom::{is_degenerate, moller, watertight};
use crate::math::{Hit, Ray};
use crate::scene::hit_filter::accept_hit;
use crate::scene::Frame;

/// Which ray/triangle kernel a structure uses.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Kernel {
    /// Woop et al. 2013, f32 with the f64 fallback: watertight (the default).
    #[default]
    Watertight,
    /// Möller–Trumbore 1997: not watertight; a measured knob.
    MollerTrumbore,
}

/// Brute force over all triangles in f32.
#[derive(Clone, Copy, Debug, Default)]
pub struct BruteF32 {
    /// The triangle test.
    pub kernel: Kernel,
}

impl Accel for BruteF32 {
    type Scratch = Counters;
    fn name(&self) -> String {
        match self.kernel {
            Kernel::Watertight => "brute".into(),
            Kernel::MollerTrumbore => "brute-mt".into(),
        }
    }
    fn update(&mut self, _frame: &Frame) -> Result<UpdateStats> {
        Ok(UpdateStats::default())
    }
    fn intersect(&self, frame: &Frame, ray: &Ray, s: &mut Counters) -> Option<Hit> {
        if !ray.is_valid() {
            return None;
        }
        crate::count!(s, rays += 1);
        crate::count!(s, tri_tests += frame.len());
        let mut best: Option<Hit> = None;
        let mut r = *ray;
        let pre = watertight::RayPre::new(ray);
        for i in 0..frame.len() as u32 {
            let [a, b, c] = frame.tri(i);
            if is_degenerate(a, b, c) {
                continue;
            }
            let h = match self.kernel {
                Kernel::Watertight => {
                    let mut p = pre;
                    p.t_max = r.t_max;
                    watertight::intersect_f32(&p, a, b, c)
                }
                Kernel::MollerTrumbore => moller::intersect(&r, a, b, c),
            };
            if let Some(h) = h.filter(|_| accept_hit(frame, i, [a, b, c], ray.origin, ray.dir)) {
                // Strictly closer only: equal t keeps the earlier (smaller) triangle index.
                if best.is_none_or(|b| h.t < b.t) {
                    r.t_max = h.t;
                    best = Some(h.hit(i, frame.mesh_of(i)));
                }
            }
        }
        best
    }
}
