//! Ray-by-ray comparison of a structure's hits with the f64 [`Reference`].
//!
//! A hit agrees when it names the same triangle (or, at an exact tie on a shared edge or vertex,
//! another triangle that the f64 test also hits at the same distance) with `|t − t_ref|` within
//! [`T_REL_TOL`] of the ray's scale. A disagreement where the triangle in question is grazed
//! (the ray passes within [`EDGE_REL_TOL`] of the scene scale of one of its edges, as f64
//! measures it) is an *edge ambiguity*: f32 rounding near an edge, counted and reported apart.
//! Everything else is a real disagreement: a hit/miss flip, a wrong triangle or a t error.

use crate::accel::Reference;
use crate::geom::watertight::{barycentrics_f64, RayPre64};
use crate::math::{Hit, Ray};
use crate::scene::Frame;

/// Relative tolerance on `t`, measured against `max(t_ref, (|o|∞ + 1) / |d|)`.
pub const T_REL_TOL: f64 = 1e-5;
/// Relative tolerance on the distance from an edge, measured against the scale
/// `|o|∞ + t·|d| + 1`, under which a disagreement counts as an edge ambiguity.
pub const EDGE_REL_TOL: f64 = 1e-5;

/// How one ray's hit compares with the reference.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Same hit or miss, same triangle, `t` within bound.
    Agree,
    /// Another triangle at the same distance that the f64 test also hits (shared edge/vertex).
    Tie,
    /// A flip caused by a ray grazing an edge within rounding distance.
    EdgeAmbiguous,
    /// A hit where the reference misses, or a miss where it hits.
    HitMiss,
    /// A different triangle, not a tie.
    WrongTriangle,
    /// The same triangle at a distance outside the bound.
    TError,
}

impl Verdict {
    /// True for a real disagreement (not agreement, tie or edge ambiguity).
    pub fn is_disagreement(self) -> bool {
        matches!(
            self,
            Verdict::HitMiss | Verdict::WrongTriangle | Verdict::TError
        )
    }
}

/// Tallies of verdicts and the largest relative t error among agreeing hits.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Tally {
    pub rays: u64,
    pub agree: u64,
    pub ties: u64,
    pub edge_ambiguous: u64,
    pub hit_miss: u64,
    pub wrong_triangle: u64,
    pub t_error: u64,
    pub max_rel_t_err: f64,
}

impl Tally {
    /// Real disagreements.
    pub fn disagreements(&self) -> u64 {
        self.hit_miss + self.wrong_triangle + self.t_error
    }
    /// Adds a verdict.
    pub fn add(&mut self, v: Verdict, rel_t_err: f64) {
        self.rays += 1;
        match v {
            Verdict::Agree => self.agree += 1,
            Verdict::Tie => self.ties += 1,
            Verdict::EdgeAmbiguous => self.edge_ambiguous += 1,
            Verdict::HitMiss => self.hit_miss += 1,
            Verdict::WrongTriangle => self.wrong_triangle += 1,
            Verdict::TError => self.t_error += 1,
        }
        if !v.is_disagreement() && rel_t_err.is_finite() {
            self.max_rel_t_err = self.max_rel_t_err.max(rel_t_err);
        }
    }
    /// Merges another tally.
    pub fn merge(&mut self, o: &Tally) {
        self.rays += o.rays;
        self.agree += o.agree;
        self.ties += o.ties;
        self.edge_ambiguous += o.edge_ambiguous;
        self.hit_miss += o.hit_miss;
        self.wrong_triangle += o.wrong_triangle;
        self.t_error += o.t_error;
        self.max_rel_t_err = self.max_rel_t_err.max(o.max_rel_t_err);
    }
}

impl std::fmt::Display for Tally {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} rays: {} agree, {} ties, {} edge-ambiguous, {} hit/miss, {} wrong triangle, {} t error (max rel t err {:.2e})",
            self.rays, self.agree, self.ties, self.edge_ambiguous, self.hit_miss,
            self.wrong_triangle, self.t_error, self.max_rel_t_err
        )
    }
}

fn scale(ray: &Ray, t: f64) -> f64 {
    ray.origin.abs().max_element() as f64 + t.max(0.0) * ray.dir.length() as f64 + 1.0
}

/// Distance (world units) from the ray's crossing of triangle `tri`'s plane to the nearest edge
/// line, negative when outside; `None` when parallel or degenerate.
pub fn edge_distance(frame: &Frame, ray: &Ray, tri: u32) -> Option<f64> {
    let p = RayPre64::new(ray);
    let [a, b, c] = frame.tri(tri);
    let bary = barycentrics_f64(&p, a, b, c)?;
    let (a, b, c) = (a.as_dvec3(), b.as_dvec3(), c.as_dvec3());
    let area2 = (b - a).cross(c - a).length();
    // b_i · height_i is the signed distance to the edge opposite vertex i.
    let lens = [(c - b).length(), (a - c).length(), (b - a).length()];
    let mut best = f64::INFINITY;
    let mut min_signed = f64::INFINITY;
    for i in 0..3 {
        if lens[i] > 0.0 {
            let d = bary[i] * area2 / lens[i];
            if d.abs() < best {
                best = d.abs();
            }
            min_signed = min_signed.min(d);
        }
    }
    Some(if min_signed < 0.0 { min_signed } else { best })
}

/// Compares `got` with the reference hit `want` for `ray`; returns the verdict and the relative
/// t error (0 for misses).
pub fn compare(frame: &Frame, ray: &Ray, got: Option<&Hit>, want: Option<&Hit>) -> (Verdict, f64) {
    let grazes = |tri: u32, t: f64| {
        edge_distance(frame, ray, tri).is_none_or(|d| d.abs() <= EDGE_REL_TOL * scale(ray, t))
    };
    // A hit on a degenerate triangle (collinear or non-finite) is never right, however close
    // to an "edge" it looks: the reference never hits one (`geom::is_degenerate`).
    if let Some(g) = got {
        let [a, b, c] = frame.tri(g.tri);
        if crate::geom::is_degenerate(a, b, c) {
            let v = if want.is_some() {
                Verdict::WrongTriangle
            } else {
                Verdict::HitMiss
            };
            return (v, 0.0);
        }
    }
    match (got, want) {
        (None, None) => (Verdict::Agree, 0.0),
        (Some(g), None) => {
            if grazes(g.tri, g.t as f64) {
                (Verdict::EdgeAmbiguous, 0.0)
            } else {
                (Verdict::HitMiss, 0.0)
            }
        }
        (None, Some(w)) => {
            if grazes(w.tri, w.t as f64) {
                (Verdict::EdgeAmbiguous, 0.0)
            } else {
                (Verdict::HitMiss, 0.0)
            }
        }
        (Some(g), Some(w)) => {
            let tw = w.t as f64;
            let denom =
                tw.max((ray.origin.abs().max_element() as f64 + 1.0) / ray.dir.length() as f64);
            let rel = ((g.t as f64) - tw).abs() / denom;
            if g.tri == w.tri {
                if rel <= T_REL_TOL {
                    (Verdict::Agree, rel)
                } else {
                    (Verdict::TError, rel)
                }
            } else if rel <= T_REL_TOL {
                // Same distance, other triangle: an exact tie if f64 also hits it, else a flip at
                // an edge within rounding.
                let p = RayPre64::new(ray);
                let [a, b, c] = frame.tri(g.tri);
                if crate::geom::watertight::intersect_f64(&p, a, b, c).is_some() {
                    (Verdict::Tie, rel)
                } else if grazes(g.tri, g.t as f64) || grazes(w.tri, tw) {
                    (Verdict::EdgeAmbiguous, rel)
                } else {
                    (Verdict::WrongTriangle, rel)
                }
            } else if grazes(g.tri, g.t as f64) || grazes(w.tri, tw) {
                (Verdict::EdgeAmbiguous, rel)
            } else {
                (Verdict::WrongTriangle, rel)
            }
        }
    }
}

/// Traces `rays` with `trace` and the [`Reference`], and tallies the verdicts (parallel).
pub fn check_rays(
    frame: &Frame,
    rays: &[Ray],
    hits: &[Option<Hit>],
) -> (Tally, Vec<(usize, Verdict)>) {
    use rayon::prelude::*;
    let reference = Reference;
    let results: Vec<(usize, Verdict, f64)> = rays
        .par_iter()
        .zip(hits.par_iter())
        .enumerate()
        .map(|(i, (r, h))| {
            let want = reference.intersect64(frame, r).map(|x| x.hit);
            let (v, e) = compare(frame, r, h.as_ref(), want.as_ref());
            (i, v, e)
        })
        .collect();
    let mut tally = Tally::default();
    let mut bad = Vec::new();
    for (i, v, e) in results {
        tally.add(v, e);
        if v.is_disagreement() {
            bad.push((i, v));
        }
    }
    (tally, bad)
}
