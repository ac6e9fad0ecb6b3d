//! The inexact motion-model knob `bvh-lerp4`: vertex positions interpolated linearly between
//! keys sampled every [`LERP_KEY_STEP`] frames, instead of the animation evaluated at each frame
//! (skinning, morph weights, slerped rotations). The error of that motion model, measured by the
//! report against the evaluated frame:
//!
//! `p(t) = (1 − w) · p(t_k) + w · p(t_{k+1})`, `w = (t − t_k) / (t_{k+1} − t_k)`,
//!
//! for `t_k ≤ t ≤ t_{k+1}`, `t_k` = the time of frame `k · LERP_KEY_STEP` (and the last frame).
//! Exact at the keys and for animations that are linear between them (an OBJ sequence sampled at
//! every file); a skin's rotating bones move along arcs, which the chords cut (holes at the
//! silhouettes, surfaces displaced along the ray).
//!
//! The wrapped structure traces the interpolated frame it keeps, whatever frame the caller
//! passes; keys are held in memory (checked against the budget, `crate::budget`).

use super::{Accel, TileRays, UpdateSplit, UpdateStats};
use crate::error::Result;
use crate::math::{Hit, Ray};
use crate::scene::{Frame, Scene};
use crate::simd::Ray4;
use glam::Vec3A;

/// Frames between two keys of `bvh-lerp4`.
pub const LERP_KEY_STEP: u32 = 4;

/// A structure `A` over vertex positions interpolated between sampled keys (module docs).
pub struct KeyLerp<A> {
    inner: A,
    /// Key times, increasing, and the positions at each.
    times: Vec<f32>,
    keys: Vec<Vec<Vec3A>>,
    /// The interpolated frame `inner` was last updated with.
    frame: Frame,
}

impl<A: Accel> KeyLerp<A> {
    /// Samples `scene` every `step` frames (and at its last frame) and wraps `inner`.
    pub fn build(scene: &Scene, inner: A, step: u32) -> Result<Self> {
        let last = scene.frame_count().saturating_sub(1);
        let step = step.max(1);
        let mut frames: Vec<u32> = (0..=last).step_by(step as usize).collect();
        if frames.last() != Some(&last) {
            frames.push(last);
        }
        let mut frame = scene.frame();
        let bytes = frames.len() as u64 * frame.positions().len() as u64 * 16;
        crate::budget::check(
            || {
                format!(
                    "{} keys of {} vertices",
                    frames.len(),
                    frame.positions().len()
                )
            },
            bytes,
        )?;
        let mut times = Vec::with_capacity(frames.len());
        let mut keys = Vec::with_capacity(frames.len());
        for f in frames {
            let t = scene.frame_time(f);
            scene.evaluate(t, &mut frame);
            times.push(t);
            keys.push(frame.positions().to_vec());
        }
        Ok(Self {
            inner,
            times,
            keys,
            frame,
        })
    }

    /// `inner` without keys: it traces the frames it is given (the exact structure).
    pub fn unsampled(inner: A) -> Self {
        Self {
            inner,
            times: Vec::new(),
            keys: Vec::new(),
            frame: Frame::empty(),
        }
    }

    /// Writes the positions interpolated at `t` (clamped to the keys' range) into `self.frame`.
    fn interpolate(&mut self, t: f32) -> Result<()> {
        let k = self
            .times
            .partition_point(|&x| x <= t)
            .clamp(1, self.times.len())
            - 1;
        let k1 = (k + 1).min(self.times.len() - 1);
        let span = self.times[k1] - self.times[k];
        let w = if span > 0.0 {
            ((t - self.times[k]) / span).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (a, b) = (&self.keys[k], &self.keys[k1]);
        self.frame
            .refill(t, a.iter().zip(b).map(|(&p, &q)| p + (q - p) * w))
    }
}

impl<A: Accel> Accel for KeyLerp<A> {
    type Scratch = A::Scratch;

    fn name(&self) -> String {
        format!("{}-lerp{LERP_KEY_STEP}", self.inner.name())
    }

    fn update(&mut self, frame: &Frame) -> Result<UpdateStats> {
        if self.keys.is_empty() || frame.positions().len() != self.keys[0].len() {
            // Not the scene the keys were sampled from: trace the frame as given.
            self.frame = frame.clone();
        } else {
            self.interpolate(frame.time())?;
        }
        self.inner.update(&self.frame)
    }

    fn update_split(&self) -> Option<UpdateSplit> {
        self.inner.update_split()
    }

    fn intersect(&self, _: &Frame, ray: &Ray, s: &mut A::Scratch) -> Option<Hit> {
        self.inner.intersect(&self.frame, ray, s)
    }

    fn occluded(&self, _: &Frame, ray: &Ray, s: &mut A::Scratch) -> bool {
        self.inner.occluded(&self.frame, ray, s)
    }

    fn intersect4(&self, _: &Frame, rays: &Ray4, s: &mut A::Scratch) -> super::Hit4 {
        self.inner.intersect4(&self.frame, rays, s)
    }

    fn trace_tile(&self, _: &Frame, tile: &TileRays, out: &mut [Option<Hit>], s: &mut A::Scratch) {
        self.inner.trace_tile(&self.frame, tile, out, s)
    }
}
