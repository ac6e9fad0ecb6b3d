//! Outward rounding from f64 to f32: `round_down(x) = max{f ∈ F32 : f ≤ x}` and
//! `round_up(x) = min{f ∈ F32 : f ≥ x}`. The cast `x as f32` rounds to nearest, so it is off by
//! at most one step, and one step of `f32::next_down` / `f32::next_up` towards the right side
//! corrects it (IEEE 754 §5.3.1 nextDown / nextUp). Used where a box computed in f64 must hold
//! every point it bounds after it is stored in f32.

/// The largest f32 `<= x` (x finite).
#[inline]
pub(crate) fn round_down(x: f64) -> f32 {
    let f = x as f32;
    if (f as f64) > x {
        f.next_down()
    } else {
        f
    }
}

/// The smallest f32 `>= x` (x finite).
#[inline]
pub(crate) fn round_up(x: f64) -> f32 {
    let f = x as f32;
    if (f as f64) < x {
        f.next_up()
    } else {
        f
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::procedural::Rng;

    /// `round_down(x) ≤ x ≤ round_up(x)`, equal to `x` when it is an f32 and one f32 step
    /// apart otherwise, at every scale and sign, subnormals, zero and past `f32::MAX` included.
    #[test]
    fn rounds_outwards_by_at_most_one_step() {
        let mut rng = Rng::new(9);
        let mut xs: Vec<f64> = vec![0.0, -0.0, 1.0, -1.0, 1e-45, -1e-45, 1e-300, 3.5e38, -3.5e38];
        for i in 0..20_000 {
            let m = rng.range(-1.0, 1.0) as f64 + rng.range(-1.0, 1.0) as f64 * 1e-9;
            xs.push(m * 10f64.powi(i % 90 - 45));
        }
        for x in xs {
            let (d, u) = (round_down(x), round_up(x));
            assert!((d as f64) <= x && x <= (u as f64), "{x}: {d} {u}");
            if (x as f32) as f64 == x {
                assert_eq!((d, u), (x as f32, x as f32), "{x}");
            } else {
                assert_eq!(d.next_up(), u, "{x}: {d} {u}");
            }
        }
    }
}
