//! Directions of a 16-ray chunk mapped by a 3×3 matrix, four lanes at a time: the object-space
//! directions `d' = L⁻¹ d` of a rigid instance (an affine map keeps the chunk's common origin,
//! which is mapped once). Per lane and coordinate `d'ᵢ = fl(fl(fl(rᵢ₀ d₀) + fl(rᵢ₁ d₁)) + fl(rᵢ₂ d₂))`
//! with the f32 rows `r` (no FMA), bit for bit [`transform_dir`], its scalar twin; the error
//! against the exact product is at most `γ₃ Σⱼ |rᵢⱼ| |dⱼ|` (Higham, *Accuracy and Stability of
//! Numerical Algorithms*, §3.1), which `docs/instances.md` adds to the culling margin.

use super::F32x4;

/// `rows · d` in f32, the scalar twin of [`transform_dirs16`].
#[inline]
pub(crate) fn transform_dir(rows: &[[f32; 3]; 3], d: [f32; 3]) -> [f32; 3] {
    rows.map(|r| r[0] * d[0] + r[1] * d[1] + r[2] * d[2])
}

/// `rows · d[.][lane]` for the 16 lanes of `d` (SoA), four lanes at a time.
#[inline]
pub(crate) fn transform_dirs16(rows: &[[f32; 3]; 3], d: &[[f32; 16]; 3]) -> [[f32; 16]; 3] {
    let mut out = [[0.0; 16]; 3];
    for c in 0..4 {
        let ld = |x: &[f32; 16]| F32x4::new(x[4 * c], x[4 * c + 1], x[4 * c + 2], x[4 * c + 3]);
        let (x, y, z) = (ld(&d[0]), ld(&d[1]), ld(&d[2]));
        for (o, r) in out.iter_mut().zip(rows) {
            let v = F32x4::splat(r[0]) * x + F32x4::splat(r[1]) * y + F32x4::splat(r[2]) * z;
            o[4 * c..4 * c + 4].copy_from_slice(&v.to_array());
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::procedural::Rng;

    /// Every lane equals the scalar twin bit for bit, zeros, huge values and NaN included.
    #[test]
    #[allow(clippy::needless_range_loop)] // lanes index several SoA arrays
    fn lanes_equal_scalar_twin() {
        let mut rng = Rng::new(7);
        let pick = |rng: &mut Rng| match rng.below(10) {
            0 => 0.0,
            1 => -0.0,
            2 => 3e38,
            3 => f32::NAN,
            4 => 1e-39,
            _ => rng.range(-3.0, 3.0),
        };
        for _ in 0..3000 {
            let rows: [[f32; 3]; 3] =
                std::array::from_fn(|_| std::array::from_fn(|_| pick(&mut rng)));
            let d: [[f32; 16]; 3] =
                std::array::from_fn(|_| std::array::from_fn(|_| pick(&mut rng)));
            let got = transform_dirs16(&rows, &d);
            for i in 0..16 {
                let want = transform_dir(&rows, [d[0][i], d[1][i], d[2][i]]);
                for a in 0..3 {
                    assert_eq!(got[a][i].to_bits(), want[a].to_bits(), "{rows:?} lane {i}");
                }
            }
        }
    }
}
