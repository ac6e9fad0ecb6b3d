//! Triangle–box overlap by separating axes (Akenine-Möller, "Fast 3D Triangle-Box Overlap
//! Testing", Journal of Graphics Tools 6(1), 2001).
//!
//! A triangle `v₀v₁v₂` and the box `c ± h` are disjoint iff some axis `a` separates their
//! projections: `min_i a·(vᵢ − c) > r` or `max_i a·(vᵢ − c) < −r`, `r = Σ_j h_j·|a_j|`. By the
//! separating axis theorem it suffices to try 13 axes: the 3 box normals, the triangle normal
//! `n = e₀ × e₁` and the 9 cross products `u_j × e_i` of the box's and the triangle's edges
//! (`e_i = v_{i+1} − v_i`). Evaluated in f64, with a relative slack of `10⁻¹²` so that touching
//! (and a rounding away from touching) counts as overlap.

use glam::DVec3;

/// True when the triangle `(a, b, c)` overlaps the closed box `center ± half` (separating axis
/// test in f64; touching counts as overlap).
pub(crate) fn tri_box_overlap(center: DVec3, half: DVec3, a: DVec3, b: DVec3, c: DVec3) -> bool {
    let v = [a - center, b - center, c - center];
    // Box normals.
    for ax in 0..3 {
        let lo = v[0][ax].min(v[1][ax]).min(v[2][ax]);
        let hi = v[0][ax].max(v[1][ax]).max(v[2][ax]);
        if lo > half[ax] || hi < -half[ax] {
            return false;
        }
    }
    let e = [v[1] - v[0], v[2] - v[1], v[0] - v[2]];
    // Triangle normal.
    let n = e[0].cross(e[1]);
    let r = half.x * n.x.abs() + half.y * n.y.abs() + half.z * n.z.abs();
    let d = n.dot(v[0]);
    if d.abs() > r * (1.0 + 1e-12) + 1e-300 {
        return false;
    }
    // Edge cross products.
    let units = [DVec3::X, DVec3::Y, DVec3::Z];
    for ei in e {
        for u in units {
            let axis = u.cross(ei);
            let p = [axis.dot(v[0]), axis.dot(v[1]), axis.dot(v[2])];
            let lo = p[0].min(p[1]).min(p[2]);
            let hi = p[0].max(p[1]).max(p[2]);
            let r = half.x * axis.x.abs() + half.y * axis.y.abs() + half.z * axis.z.abs();
            let slack = r * 1e-12;
            if lo > r + slack || hi < -r - slack {
                return false;
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::procedural::Rng;

    fn cube(a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> bool {
        let v = |p: [f64; 3]| DVec3::from(p);
        tri_box_overlap(DVec3::ZERO, DVec3::ONE, v(a), v(b), v(c))
    }

    /// The box `[-1, 1]³` against triangles whose answer is known, one per kind of axis that
    /// decides it.
    #[test]
    fn each_kind_of_separating_axis_decides() {
        // Inside; crossing the box with no vertex inside.
        assert!(cube([0.1, 0.1, 0.1], [0.2, 0.1, 0.1], [0.1, 0.2, 0.1]));
        assert!(cube([-5.0, -5.0, 0.0], [5.0, -5.0, 0.0], [0.0, 5.0, 0.0]));
        // A box normal: touching the face x = 1 overlaps, a hair beyond it does not.
        assert!(cube([1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 1.0, 0.0]));
        assert!(!cube([1.001, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 1.0, 0.0]));
        // The triangle's normal: the plane x + y + z = 3.3 passes beyond the corner (1, 1, 1),
        // x + y + z = 2.9 cuts it off (both triangles' boxes overlap the box).
        assert!(!cube([3.3, 0.0, 0.0], [0.0, 3.3, 0.0], [0.0, 0.0, 3.3]));
        assert!(cube([2.9, 0.0, 0.0], [0.0, 2.9, 0.0], [0.0, 0.0, 2.9]));
        // An edge cross product: in the plane z = 0, through the box, beyond the corner
        // (1, 1) across the edge x + y = 2.3; across x + y = 1.9 it overlaps.
        assert!(!cube([1.5, 0.8, 0.0], [0.8, 1.5, 0.0], [3.0, 3.0, 0.0]));
        assert!(cube([1.1, 0.8, 0.0], [0.8, 1.1, 0.0], [3.0, 3.0, 0.0]));
    }

    /// A triangle with a sampled point inside the box always overlaps it.
    #[test]
    fn a_point_inside_means_overlap() {
        let mut rng = Rng::new(11);
        let mut inside = 0;
        for _ in 0..3000 {
            let mut p = || {
                DVec3::new(
                    rng.range(-3.0, 3.0) as f64,
                    rng.range(-3.0, 3.0) as f64,
                    rng.range(-3.0, 3.0) as f64,
                )
            };
            let (a, b, c) = (p(), p(), p());
            let hit = (0..=10).any(|s| {
                (0..=10 - s).any(|w| {
                    let (bs, bw) = (s as f64 / 10.0, w as f64 / 10.0);
                    let q = a * (1.0 - bs - bw) + b * bs + c * bw;
                    q.abs().max_element() < 1.0
                })
            });
            if hit {
                inside += 1;
                assert!(tri_box_overlap(DVec3::ZERO, DVec3::ONE, a, b, c));
            }
        }
        assert!(inside > 300, "{inside}");
    }
}
