//! Least-squares affine fit of a cluster's motion (Günther et al. 2006, §3; lecture notes,
//! "Movement Decomposition").
//!
//! For rest positions `p_i` and positions `q_i` at one sampled frame, the affine map `A = [M | b]`
//! minimising `Σ‖M·p_i + b − q_i‖² + λ‖M − I‖²_F` solves the normal equations. With the points
//! centred (`p' = p − p̄`, `q' = q − q̄`) they split into `b = q̄ − M·p̄` and the 3×3 system
//! `M·(Σ p'p'ᵀ + λI) = Σ q'p'ᵀ + λI`, solved in f64. The small ridge term `λ = ε·tr(Σ p'p'ᵀ)`
//! pulls a nearly planar or tiny cluster towards a pure translation instead of an arbitrary
//! (possibly singular) `M`; a fit whose `M` is still near singular (condition number above
//! [`MAX_CONDITION`]) is replaced by the translation-only fit `M = I, b = q̄ − p̄`.

use glam::{DMat3, DVec3};

/// Ridge weight `ε` of the regularisation, relative to the trace of the scatter matrix.
pub(crate) const RIDGE: f64 = 1e-9;
/// Largest accepted condition number `‖M‖_F·‖M⁻¹‖_F` of a fitted (or interpolated) transform.
pub(crate) const MAX_CONDITION: f64 = 1e4;
/// Smallest accepted mean scale `|det M|^(1/3)` of a transform (and the inverse of the largest).
pub(crate) const MIN_SCALE: f64 = 1e-3;

/// An affine map `x ↦ m·x + b` in f64.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Affine64 {
    pub m: DMat3,
    pub b: DVec3,
}

impl Default for Affine64 {
    fn default() -> Self {
        Self::IDENTITY
    }
}

/// How a transform was obtained.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum FitKind {
    /// Full affine least squares (with the tiny ridge term).
    Affine,
    /// The fitted `M` was near singular or not finite: translation only.
    Translation,
}

impl Affine64 {
    /// The identity.
    pub const IDENTITY: Affine64 = Affine64 {
        m: DMat3::IDENTITY,
        b: DVec3::ZERO,
    };

    /// `m·p + b`.
    #[inline]
    pub fn apply(&self, p: DVec3) -> DVec3 {
        self.m * p + self.b
    }

    /// `m·d` (a direction).
    #[inline]
    pub fn apply_dir(&self, d: DVec3) -> DVec3 {
        self.m * d
    }

    /// The inverse map, or `None` when `m` is near singular ([`condition`](Self::condition)
    /// above [`MAX_CONDITION`]) or not finite.
    pub fn inverse(&self) -> Option<Affine64> {
        if !self.is_well_conditioned() {
            return None;
        }
        let mi = self.m.inverse();
        let inv = Affine64 {
            m: mi,
            b: -(mi * self.b),
        };
        (inv.m.is_finite() && inv.b.is_finite()).then_some(inv)
    }

    /// `‖M‖_F·‖M⁻¹‖_F` (infinite for a singular or non-finite `M`).
    pub fn condition(&self) -> f64 {
        let det = self.m.determinant();
        if !det.is_finite() || !self.m.is_finite() {
            return f64::INFINITY;
        }
        let fro = |m: &DMat3| {
            (m.x_axis.length_squared() + m.y_axis.length_squared() + m.z_axis.length_squared())
                .sqrt()
        };
        let n = fro(&self.m);
        // A relative determinant test first, so that `inverse` is never taken of a matrix whose
        // determinant underflows against its size.
        if det.abs() <= 1e-300 || det.abs() < (n * n * n) * 1e-15 {
            return f64::INFINITY;
        }
        // A cluster squashed or blown up by more than 1000× is treated as near singular too: its
        // rest-space boxes would be stretched by the same factor.
        let scale = det.abs().cbrt();
        if !(MIN_SCALE..=1.0 / MIN_SCALE).contains(&scale) {
            return f64::INFINITY;
        }
        let c = n * fro(&self.m.inverse());
        if c.is_finite() {
            c
        } else {
            f64::INFINITY
        }
    }

    /// True when the map is finite and its condition number is at most [`MAX_CONDITION`].
    pub fn is_well_conditioned(&self) -> bool {
        self.b.is_finite() && self.condition() <= MAX_CONDITION
    }

    /// The entry-wise blend `(1 − s)·self + s·o` (used between sampled frames).
    pub fn lerp(&self, o: &Affine64, s: f64) -> Affine64 {
        Affine64 {
            m: self.m * (1.0 - s) + o.m * s,
            b: self.b.lerp(o.b, s),
        }
    }
}

/// Running sums of the normal equations for one cluster and frame, so that points can be added
/// one at a time without storing them.
#[derive(Clone, Copy, Debug)]
pub(crate) struct FitAccum {
    n: f64,
    sp: DVec3,
    sq: DVec3,
    /// Σ p pᵀ and Σ q pᵀ (raw, centred at the end).
    spp: DMat3,
    sqp: DMat3,
    /// A shift subtracted from every point before accumulating (the first rest point), which
    /// keeps the raw sums well scaled far from the origin.
    shift_p: Option<DVec3>,
    shift_q: DVec3,
}

impl Default for FitAccum {
    // Not derived: glam's `DMat3::default()` is the identity, the sums must start at zero.
    fn default() -> Self {
        Self {
            n: 0.0,
            sp: DVec3::ZERO,
            sq: DVec3::ZERO,
            spp: DMat3::ZERO,
            sqp: DMat3::ZERO,
            shift_p: None,
            shift_q: DVec3::ZERO,
        }
    }
}

fn outer(a: DVec3, b: DVec3) -> DMat3 {
    // Column j is a·b_j.
    DMat3::from_cols(a * b.x, a * b.y, a * b.z)
}

impl FitAccum {
    /// Adds a rest point `p` and its position `q` in the frame.
    #[inline]
    pub(crate) fn add(&mut self, p: DVec3, q: DVec3) {
        let (sp, sq) = match self.shift_p {
            Some(s) => (s, self.shift_q),
            None => {
                self.shift_p = Some(p);
                self.shift_q = q;
                (p, q)
            }
        };
        let (p, q) = (p - sp, q - sq);
        self.n += 1.0;
        self.sp += p;
        self.sq += q;
        self.spp += outer(p, p);
        self.sqp += outer(q, p);
    }

    /// Number of points added.
    pub(crate) fn count(&self) -> usize {
        self.n as usize
    }

    /// The least-squares affine map and how it was obtained (identity for no points).
    pub(crate) fn solve(&self) -> (Affine64, FitKind) {
        let Some(shift_p) = self.shift_p else {
            return (Affine64::IDENTITY, FitKind::Translation);
        };
        let n = self.n;
        let pm = self.sp / n;
        let qm = self.sq / n;
        // Centred scatter matrices.
        let cpp = self.spp - outer(pm, pm) * n;
        let cqp = self.sqp - outer(qm, pm) * n;
        let tr = cpp.x_axis.x + cpp.y_axis.y + cpp.z_axis.z;
        let translation = Affine64 {
            m: DMat3::IDENTITY,
            b: (qm + self.shift_q) - (pm + shift_p),
        };
        if !(tr.is_finite() && tr > 0.0) {
            return (translation, FitKind::Translation);
        }
        let lambda = RIDGE * tr;
        let a = cpp + DMat3::IDENTITY * lambda;
        let rhs = cqp + DMat3::IDENTITY * lambda;
        let det = a.determinant();
        if !(det.is_finite() && det > 0.0) {
            return (translation, FitKind::Translation);
        }
        let m = rhs * a.inverse();
        // b maps the (unshifted) rest centroid onto the frame centroid.
        let b = (qm + self.shift_q) - m * (pm + shift_p);
        let fit = Affine64 { m, b };
        if fit.is_well_conditioned() {
            (fit, FitKind::Affine)
        } else {
            (translation, FitKind::Translation)
        }
    }
}

/// Fits the affine map taking `rest[i]` to `cur[i]` (see the module docs).
#[cfg(test)]
pub(crate) fn fit_affine(rest: &[DVec3], cur: &[DVec3]) -> (Affine64, FitKind) {
    let mut acc = FitAccum::default();
    for (&p, &q) in rest.iter().zip(cur) {
        acc.add(p, q);
    }
    acc.solve()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cluster_space_ray_keeps_t() {
        // H9: o' + t·d' = M⁻¹(o + t·d − b) without renormalising, for random affine maps.
        let mut rng = crate::scene::procedural::Rng::new(9);
        for _ in 0..200 {
            let mut r = || rng.range(-1.0, 1.0) as f64;
            let m = DMat3::from_cols(
                DVec3::new(1.0 + r(), r() * 0.5, r() * 0.5),
                DVec3::new(r() * 0.5, 1.0 + r(), r() * 0.5),
                DVec3::new(r() * 0.5, r() * 0.5, 1.0 + r()),
            );
            let a = Affine64 {
                m,
                b: DVec3::new(r(), r(), r()) * 10.0,
            };
            let Some(inv) = a.inverse() else {
                continue;
            };
            let (o, d) = (DVec3::new(r(), r(), r()) * 5.0, DVec3::new(r(), r(), r()));
            let t = r().abs() * 10.0;
            let world = o + d * t;
            let local = inv.apply(o) + inv.apply_dir(d) * t;
            let back = a.apply(local);
            assert!((back - world).length() <= 1e-9 * (1.0 + world.length()) * a.condition());
        }
        // Near-singular maps are rejected.
        let flat = Affine64 {
            m: DMat3::from_diagonal(DVec3::new(1.0, 1e-6, 1.0)),
            b: DVec3::ZERO,
        };
        assert!(flat.inverse().is_none());
        let tiny = Affine64 {
            m: DMat3::from_diagonal(DVec3::splat(1e-6)),
            b: DVec3::ZERO,
        };
        assert!(tiny.inverse().is_none());
    }

    fn pts() -> Vec<DVec3> {
        let mut v = Vec::new();
        let mut s = 1u64;
        for _ in 0..50 {
            let mut r = || {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
            };
            v.push(DVec3::new(r(), r(), r()));
        }
        v
    }

    #[test]
    fn recovers_an_exact_affine_map() {
        let m = DMat3::from_cols(
            DVec3::new(1.2, 0.1, -0.3),
            DVec3::new(0.2, 0.9, 0.1),
            DVec3::new(-0.1, 0.4, 1.5),
        );
        let a = Affine64 {
            m,
            b: DVec3::new(3.0, -2.0, 0.5),
        };
        let p = pts();
        let q: Vec<_> = p.iter().map(|&x| a.apply(x)).collect();
        let (f, kind) = fit_affine(&p, &q);
        assert_eq!(kind, FitKind::Affine);
        for (x, y) in p.iter().zip(&q) {
            assert!(
                (f.apply(*x) - *y).length() < 1e-6,
                "{:?} {:?} {:?}",
                f,
                a,
                kind
            );
        }
    }

    #[test]
    fn planar_and_tiny_clusters_do_not_blow_up() {
        // Coplanar points translated: the ridge keeps M at the identity in the normal direction.
        let p: Vec<_> = pts().iter().map(|v| DVec3::new(v.x, v.y, 0.0)).collect();
        let q: Vec<_> = p.iter().map(|&v| v + DVec3::new(0.0, 0.0, 1.0)).collect();
        let (f, _) = fit_affine(&p, &q);
        assert!(f.m.is_finite() && f.b.is_finite());
        for (x, y) in p.iter().zip(&q) {
            assert!((f.apply(*x) - *y).length() < 1e-6);
        }
        // One point, or a collapsing cluster: translation only.
        let (f, kind) = fit_affine(&[DVec3::ONE], &[DVec3::ZERO]);
        assert_eq!(kind, FitKind::Translation);
        assert_eq!(f.apply(DVec3::ONE), DVec3::ZERO);
        let q: Vec<_> = p.iter().map(|v| *v * 1e-7).collect();
        let (f, kind) = fit_affine(&pts(), &q);
        assert_eq!(kind, FitKind::Translation);
        assert!(f.inverse().is_some());
    }
}
