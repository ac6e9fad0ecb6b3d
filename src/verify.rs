//! Ray-by-ray comparison of a structure's hits with the f64 [`Reference`](crate::Reference), with verdicts that
//! cannot excuse an error: a disagreement counts as *edge-ambiguous* only inside a bound derived
//! from the f32 rounding of the watertight kernel (Woop, Benthin and Wald, JCGT 2013; the error
//! analysis of Pharr, Jakob and Humphreys, *Physically Based Rendering* 3rd ed., §3.9.6
//! "Conservative ray–triangle intersection"; derivation in `docs/verify-bounds.md`).
//!
//! **The bound.** With `u = 2⁻²⁴` and `γ_n = n·u / (1 − n·u)`, for a ray and a triangle whose
//! vertices, translated to the ray origin (`a = v − o`) and sheared (`x' = a_x − s_x·a_z`,
//! `y' = a_y − s_y·a_z`, `z' = s_z·a_z`), have largest magnitudes `X`, `Y`, `Z` (and `A = max |a_z|`):
//!
//! * sheared coordinates: `δx = γ₅ (X + A)`, `δy = γ₅ (Y + A)`, `δz_i = γ₃ |z'_i| ≤ γ₃ Z`;
//! * each edge function `e_i = x'_j y'_k − y'_j x'_k`: `δe = 2 (γ₂ X Y + δy X + δx Y)` (pbrt);
//! * the distance `t = Σ e_i z'_i / D`, `D = Σ e_i`: since `Σ e_i (z'_i − t) = 0`, perturbed edge
//!   functions move `t` by `Σ ε_i (z'_i − t) / D` only, so with `S = Σ |e_i| + 3δe`,
//!   `δt = (δe Σ|z'_i − t| + γ₃ Z S + γ₃ Σ (|e_i| + δe)(|z'_i| + γ₃ Z) + γ₂ |t| S) / (|D| − 3δe)
//!   + (γ₂ + 2u) |t|` (perturbations, the numerator's and determinant's rounding, the division,
//!   and rounding the two compared distances to f32); infinite when `|D| ≤ 3δe`.
//!
//! The f32 kernel can flip the sign of `e_i` only when `|e_i| ≤ δe` (the ray passes within `δe`
//! of edge `i`, in the kernel's own units), and its `t` is within `δt` of the exact one.
//!
//! **Verdicts** (hit `got` of the structure, `want` of the reference, exact `t` of each):
//! * same triangle: [`Verdict::Agree`] if `|t − t_ref| ≤ δt`, else [`Verdict::TError`];
//! * another triangle that f64 also hits at a distance within the bound: [`Verdict::Tie`];
//! * another triangle, distances within the bound, and the ray within `δe` of an edge of *both*
//!   triangles: [`Verdict::EdgeAmbiguous`] — also when only the reported triangle is grazed but
//!   its exact plane distance equals the reference's within the bounds (its edge lies on the
//!   reference's surface: coplanar overlapping faces or a T-junction; BoxAnimated has one such
//!   ray in 1.8M, hit alike by every f32 structure); distances within the bound otherwise:
//!   [`Verdict::WrongTriangle`];
//! * another triangle at a distance beyond the bound (farther: a ray through a crack; closer: a
//!   surface in front that is not there): [`Verdict::Leak`];
//! * a hit where the reference misses: [`Verdict::FalseHit`], edge-ambiguous only when the ray is
//!   within `δe` of an edge of the hit triangle; a miss where it hits: [`Verdict::Hole`], likewise
//!   for the reference's triangle;
//! * **the ends of the ray's range** are edges too: the f32 kernel accepts a hit when its own
//!   `t' ∈ [t_min, t_max]` and `|t' − t| ≤ δt`, the reference when its f64 `t` is, so the two can
//!   decide differently only when the exact `t` is within `δt` of `t_min` or `t_max` (an origin
//!   on the triangle, a shadow ray ending on its surface). A hit/miss flip, or a closer triangle
//!   that one side took and the other cut off, is edge-ambiguous when that triangle's exact `t`
//!   is within its `δt` of an end of the range and the ray is inside it (within `δe`)
//!   ([`KernelBound::at_range_end`]).

use crate::accel::ReferenceIndex;
use crate::geom::watertight::{barycentrics_f64, RayPre64};
use crate::math::{Hit, Ray};
use crate::scene::Frame;
use glam::Vec3A;

/// The unit roundoff of f32, `u = 2⁻²⁴`.
pub const F32_UNIT_ROUNDOFF: f64 = 1.0 / 16_777_216.0;

/// `γ_n = n·u / (1 − n·u)` for f32 (Higham; pbrt's `gamma(n)`).
#[inline]
pub fn gamma(n: u32) -> f64 {
    let nu = n as f64 * F32_UNIT_ROUNDOFF;
    nu / (1.0 - nu)
}

/// The f32 watertight kernel's error bounds for one ray and one triangle, evaluated in f64.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KernelBound {
    /// The exact edge functions `U, V, W` (f64 of the f32 inputs).
    pub e: [f64; 3],
    /// Bound on the f32 kernel's error in each edge function.
    pub delta_e: f64,
    /// The exact distance along the ray to the triangle's plane (NaN when parallel).
    pub t: f64,
    /// Bound on the f32 kernel's error in `t` (infinite when the plane is parallel).
    pub delta_t: f64,
}

impl KernelBound {
    /// True when the ray passes within the bound of an edge: an f32 sign flip is possible.
    pub fn grazes(&self) -> bool {
        self.e.iter().any(|e| e.abs() <= self.delta_e)
    }

    /// True when the exact edge functions put the ray inside the triangle, each sign within
    /// `δe` of the others' (so the f32 kernel can count it inside).
    pub fn inside(&self) -> bool {
        self.e.iter().all(|e| *e >= -self.delta_e) || self.e.iter().all(|e| *e <= self.delta_e)
    }

    /// True when the ray is inside the triangle (within `δe`) and the exact distance to its plane
    /// is within `δt` of `t_min` or `t_max`: the f32 kernel's range test can then decide either
    /// way (derivation in `docs/verify-bounds.md`, "The ends of the range").
    pub fn at_range_end(&self, t_min: f64, t_max: f64) -> bool {
        let near = |end: f64| (self.t - end).abs() <= self.delta_t;
        self.inside() && (!self.delta_t.is_finite() || near(t_min) || near(t_max))
    }

    /// Smallest `|e_i|` over `δe` (≤ 1: within the bound of an edge).
    pub fn edge_margin(&self) -> f64 {
        let m = self.e.iter().fold(f64::INFINITY, |m, e| m.min(e.abs()));
        if self.delta_e > 0.0 {
            m / self.delta_e
        } else if m == 0.0 {
            0.0
        } else {
            f64::INFINITY
        }
    }
}

/// The bound of the module doc for `ray` against triangle `(v0, v1, v2)`.
pub fn kernel_bound(p: &RayPre64, v0: Vec3A, v1: Vec3A, v2: Vec3A) -> KernelBound {
    let (kx, ky, kz) = (p.kx, p.ky, p.kz);
    let mut xs = [0.0; 3];
    let mut ys = [0.0; 3];
    let mut zs = [0.0; 3];
    let mut az = 0.0f64;
    for (i, v) in [v0, v1, v2].into_iter().enumerate() {
        let a = v.as_dvec3() - p.org;
        xs[i] = a[kx] - p.sx * a[kz];
        ys[i] = a[ky] - p.sy * a[kz];
        zs[i] = p.sz * a[kz];
        az = az.max(a[kz].abs());
    }
    let max_abs = |v: &[f64; 3]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let (mx, my, mz) = (max_abs(&xs), max_abs(&ys), max_abs(&zs));
    // `|s_x a_z| ≤ |a_z|` (dominant axis): the unscaled depth bounds the shear's terms.
    let dx = gamma(5) * (mx + az);
    let dy = gamma(5) * (my + az);
    let dz = gamma(3) * mz;
    let delta_e = 2.0 * (gamma(2) * mx * my + dy * mx + dx * my);
    // U from (B, C), V from (C, A), W from (A, B), as in the kernel.
    let e = [
        xs[2] * ys[1] - ys[2] * xs[1],
        xs[0] * ys[2] - ys[0] * xs[2],
        xs[1] * ys[0] - ys[1] * xs[0],
    ];
    let det = e[0] + e[1] + e[2];
    let sum_e: f64 = e.iter().map(|x| x.abs()).sum::<f64>() + 3.0 * delta_e;
    let room = det.abs() - 3.0 * delta_e;
    let (t, delta_t) = if det != 0.0 && det.is_finite() {
        let t = (e[0] * zs[0] + e[1] * zs[1] + e[2] * zs[2]) / det;
        let spread: f64 = zs.iter().map(|z| (z - t).abs()).sum();
        let ez: f64 = (0..3)
            .map(|i| (e[i].abs() + delta_e) * (zs[i].abs() + dz))
            .sum();
        let delta_t = if room > 0.0 {
            (delta_e * spread + dz * sum_e + gamma(3) * ez + gamma(2) * t.abs() * sum_e) / room
                + (gamma(2) + 2.0 * F32_UNIT_ROUNDOFF) * t.abs()
        } else {
            f64::INFINITY
        };
        (t, delta_t)
    } else {
        (f64::NAN, f64::INFINITY)
    };
    KernelBound {
        e,
        delta_e,
        t,
        delta_t,
    }
}

/// How one ray's hit compares with the reference.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Verdict {
    /// Same hit or miss, same triangle, `t` within the bound.
    Agree,
    /// Another triangle at the same distance that the f64 test also hits (shared edge/vertex).
    Tie,
    /// A flip that f32 rounding of the kernel can explain: distances within the bound and the ray
    /// within the bound of an edge of both triangles (or, for a hit/miss flip, of the one), or
    /// a triangle whose exact distance is within the bound of an end of the ray's range.
    EdgeAmbiguous,
    /// A miss where the reference hits, not near an edge of its triangle.
    Hole,
    /// A hit where the reference misses, not near an edge of the hit triangle.
    FalseHit,
    /// Another triangle at a distance beyond the bound: a different surface farther along the
    /// ray (through a crack) or closer (in front of the true one).
    Leak,
    /// Another triangle at the same distance within the bound, not a tie nor an edge ambiguity.
    WrongTriangle,
    /// The same triangle at a distance outside the bound.
    TError,
}

impl Verdict {
    /// Every verdict, in report order.
    pub const ALL: [Verdict; 8] = [
        Verdict::Agree,
        Verdict::Tie,
        Verdict::EdgeAmbiguous,
        Verdict::Hole,
        Verdict::FalseHit,
        Verdict::Leak,
        Verdict::WrongTriangle,
        Verdict::TError,
    ];

    /// True for a real disagreement (not agreement, tie or edge ambiguity).
    pub fn is_disagreement(self) -> bool {
        matches!(
            self,
            Verdict::Hole
                | Verdict::FalseHit
                | Verdict::Leak
                | Verdict::WrongTriangle
                | Verdict::TError
        )
    }

    /// Short name (report columns).
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Agree => "agree",
            Verdict::Tie => "tie",
            Verdict::EdgeAmbiguous => "edge-ambiguous",
            Verdict::Hole => "hole",
            Verdict::FalseHit => "false hit",
            Verdict::Leak => "leak",
            Verdict::WrongTriangle => "wrong triangle",
            Verdict::TError => "t error",
        }
    }
}

/// Tallies of verdicts and the largest relative t error among agreeing hits.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Tally {
    /// Rays compared.
    pub rays: u64,
    /// [`Verdict::Agree`].
    pub agree: u64,
    /// [`Verdict::Tie`].
    pub ties: u64,
    /// [`Verdict::EdgeAmbiguous`].
    pub edge_ambiguous: u64,
    /// [`Verdict::Hole`].
    pub holes: u64,
    /// [`Verdict::FalseHit`].
    pub false_hits: u64,
    /// [`Verdict::Leak`].
    pub leaks: u64,
    /// [`Verdict::WrongTriangle`].
    pub wrong_triangle: u64,
    /// [`Verdict::TError`].
    pub t_error: u64,
    /// Largest `|t − t_ref| / max(t_ref, (|o|∞ + 1)/|d|)` among agreeing hits and ties.
    pub max_rel_t_err: f64,
}

impl Tally {
    /// Real disagreements.
    pub fn disagreements(&self) -> u64 {
        self.holes + self.false_hits + self.leaks + self.wrong_triangle + self.t_error
    }
    /// Holes and false hits together.
    pub fn hit_miss(&self) -> u64 {
        self.holes + self.false_hits
    }
    /// The count of one verdict.
    pub fn count(&self, v: Verdict) -> u64 {
        match v {
            Verdict::Agree => self.agree,
            Verdict::Tie => self.ties,
            Verdict::EdgeAmbiguous => self.edge_ambiguous,
            Verdict::Hole => self.holes,
            Verdict::FalseHit => self.false_hits,
            Verdict::Leak => self.leaks,
            Verdict::WrongTriangle => self.wrong_triangle,
            Verdict::TError => self.t_error,
        }
    }
    fn slot(&mut self, v: Verdict) -> &mut u64 {
        match v {
            Verdict::Agree => &mut self.agree,
            Verdict::Tie => &mut self.ties,
            Verdict::EdgeAmbiguous => &mut self.edge_ambiguous,
            Verdict::Hole => &mut self.holes,
            Verdict::FalseHit => &mut self.false_hits,
            Verdict::Leak => &mut self.leaks,
            Verdict::WrongTriangle => &mut self.wrong_triangle,
            Verdict::TError => &mut self.t_error,
        }
    }
    /// Adds a verdict.
    pub fn add(&mut self, v: Verdict, rel_t_err: f64) {
        self.rays += 1;
        *self.slot(v) += 1;
        if matches!(v, Verdict::Agree | Verdict::Tie) && rel_t_err.is_finite() {
            self.max_rel_t_err = self.max_rel_t_err.max(rel_t_err);
        }
    }
    /// Merges another tally.
    pub fn merge(&mut self, o: &Tally) {
        self.rays += o.rays;
        for v in Verdict::ALL {
            *self.slot(v) += o.count(v);
        }
        self.max_rel_t_err = self.max_rel_t_err.max(o.max_rel_t_err);
    }
}

impl std::fmt::Display for Tally {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} rays: {} agree, {} ties, {} edge-ambiguous, {} holes, {} false hits, {} leaks, {} wrong triangle, {} t error (max rel t err {:.2e})",
            self.rays, self.agree, self.ties, self.edge_ambiguous, self.holes, self.false_hits,
            self.leaks, self.wrong_triangle, self.t_error, self.max_rel_t_err
        )
    }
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

/// `|t − t_ref|` relative to `max(t_ref, (|o|∞ + 1) / |d|)` (the figure of `max_rel_t_err`).
fn rel_t_err(ray: &Ray, t: f64, t_ref: f64) -> f64 {
    let denom = t_ref.max((ray.origin.abs().max_element() as f64 + 1.0) / ray.dir.length() as f64);
    (t - t_ref).abs() / denom
}

/// True when the reported triangle's own plane meets the ray where the reference's hit is (within
/// both bounds): the reported triangle's edge lies on the reference's surface there (coplanar
/// overlapping faces, a T-junction), so rounding at that one edge is the whole difference.
fn same_point(bg: &KernelBound, tw: f64, dw: f64) -> bool {
    (bg.t - tw).abs() <= bg.delta_t + dw
}

/// Compares `got` with the reference hit `want` for `ray`; returns the verdict and the relative
/// t error (0 for misses).
pub fn compare(frame: &Frame, ray: &Ray, got: Option<&Hit>, want: Option<&Hit>) -> (Verdict, f64) {
    let p = RayPre64::new(ray);
    let bound = |tri: u32| {
        let [a, b, c] = frame.tri(tri);
        kernel_bound(&p, a, b, c)
    };
    let ambiguous = |b: &KernelBound| b.grazes() || b.at_range_end(p.t_min, p.t_max);
    // A hit on a degenerate triangle (collinear or non-finite) is never right, however close
    // to an "edge" it looks: the reference never hits one (`geom::is_degenerate`).
    if let Some(g) = got {
        let [a, b, c] = frame.tri(g.tri);
        if crate::geom::is_degenerate(a, b, c) {
            return match want {
                None => (Verdict::FalseHit, 0.0),
                Some(w) => {
                    let rel = rel_t_err(ray, g.t as f64, w.t as f64);
                    let v = if (g.t as f64 - w.t as f64).abs() <= bound(w.tri).delta_t {
                        Verdict::WrongTriangle
                    } else {
                        Verdict::Leak
                    };
                    (v, rel)
                }
            };
        }
    }
    match (got, want) {
        (None, None) => (Verdict::Agree, 0.0),
        (Some(g), None) => {
            if ambiguous(&bound(g.tri)) {
                (Verdict::EdgeAmbiguous, 0.0)
            } else {
                (Verdict::FalseHit, 0.0)
            }
        }
        (None, Some(w)) => {
            if ambiguous(&bound(w.tri)) {
                (Verdict::EdgeAmbiguous, 0.0)
            } else {
                (Verdict::Hole, 0.0)
            }
        }
        (Some(g), Some(w)) => {
            let (tg, tw) = (g.t as f64, w.t as f64);
            let rel = rel_t_err(ray, tg, tw);
            let bw = bound(w.tri);
            if g.tri == w.tri {
                let v = if (tg - tw).abs() <= bw.delta_t {
                    Verdict::Agree
                } else {
                    Verdict::TError
                };
                return (v, rel);
            }
            let bg = bound(g.tri);
            // Both reported distances are within their triangle's bound of the exact ones, so
            // they can differ by at most the two bounds plus the planes' own separation; at a
            // shared edge that separation vanishes.
            let same_t = (tg - tw).abs() <= bg.delta_t + bw.delta_t;
            if !same_t {
                // The closer triangle is one the other side cut off at an end of the range.
                let near = if tg < tw { &bg } else { &bw };
                let v = if near.at_range_end(p.t_min, p.t_max) {
                    Verdict::EdgeAmbiguous
                } else {
                    Verdict::Leak
                };
                return (v, rel);
            }
            let [a, b, c] = frame.tri(g.tri);
            let seen =
                crate::scene::hit_filter::accept_hit(frame, g.tri, [a, b, c], ray.origin, ray.dir);
            if seen && crate::geom::watertight::intersect_f64(&p, a, b, c).is_some() {
                (Verdict::Tie, rel)
            } else if bg.grazes() && (bw.grazes() || same_point(&bg, tw, bw.delta_t)) {
                (Verdict::EdgeAmbiguous, rel)
            } else if bg.at_range_end(p.t_min, p.t_max) || bw.at_range_end(p.t_min, p.t_max) {
                // Both at the same distance and one of them at an end of the range: the side
                // that kept it and the side that cut it off see the same two surfaces.
                (Verdict::EdgeAmbiguous, rel)
            } else {
                (Verdict::WrongTriangle, rel)
            }
        }
    }
}

/// Compares `hits` with the [`Reference`](crate::Reference)'s hits of `rays` and tallies the verdicts (parallel);
/// also returns the indices and verdicts of the real disagreements.
pub fn check_rays(
    frame: &Frame,
    rays: &[Ray],
    hits: &[Option<Hit>],
) -> (Tally, Vec<(usize, Verdict)>) {
    use rayon::prelude::*;
    let reference = ReferenceIndex::new(frame);
    let results: Vec<(usize, Verdict, f64)> = rays
        .par_iter()
        .zip(hits.par_iter())
        .enumerate()
        .map(|(i, (r, h))| {
            let want = reference.intersect(frame, r);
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
