//! The grid with another ray/triangle kernel: a measured inexact knob. [`GridKernel<K>`] wraps a
//! [`Grid`] (same build) and traces every ray by the 3D-DDA instantiated for kernel `K`
//! (`traverse::intersect_dda_with`), so the exact grid's code paths are untouched.

use super::{traverse, Grid, GridScratch};
use crate::accel::{Accel, UpdateStats};
use crate::error::Result;
use crate::geom::kernel::TriKernel;
use crate::math::{Hit, Ray};
use crate::scene::Frame;
use std::marker::PhantomData;

/// A per-frame grid traced per ray with kernel `K` (e.g. [`crate::geom::kernel::MollerTrumbore`]).
pub struct GridKernel<K: TriKernel> {
    grid: Grid,
    _kernel: PhantomData<K>,
}

impl<K: TriKernel> Default for GridKernel<K> {
    fn default() -> Self {
        Self {
            grid: Grid::dda(),
            _kernel: PhantomData,
        }
    }
}

impl<K: TriKernel> Accel for GridKernel<K> {
    type Scratch = GridScratch;

    fn name(&self) -> String {
        format!("{}{}", self.grid.name(), K::SUFFIX)
    }

    fn update(&mut self, frame: &Frame) -> Result<UpdateStats> {
        self.grid.update(frame)
    }

    fn intersect(&self, frame: &Frame, ray: &Ray, s: &mut GridScratch) -> Option<Hit> {
        debug_assert_eq!(frame.len(), self.grid.tri_count, "trace the updated frame");
        traverse::intersect_dda_with::<K>(&self.grid, frame, ray, s)
    }
}
