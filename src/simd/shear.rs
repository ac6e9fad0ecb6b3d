//! The watertight test's per-ray set-up (Woop, Benthin, Wald, JCGT 2(1), 2013, §3: dominant axis
//! `kz = argmax |d|`, the two others `kx, ky` swapped when `d[kz] < 0`, shear constants
//! `Sx = d[kx]/d[kz]`, `Sy = d[ky]/d[kz]`, `Sz = 1/d[kz]`) computed four lanes at a time with
//! [`F32x4`], bit for bit [`RayPre::new`](crate::geom::watertight::RayPre::new) per lane.
//!
//! The scalar kernel compares `|d|` in f64; the conversion of an f32 is exact, so the f32
//! comparisons here give the same axes, ties and NaN outcomes (the same comparison sequence:
//! `kz = 0` when `a0 >= a1 && a0 >= a2`, else `1` when `a1 >= a2`, else `2`). The divisions are
//! the same IEEE f32 divisions.

use super::{F32x4, M32x4};

/// The axis choice of four lanes: `z0` / `z1` the lanes with `kz = 0` / `kz = 1` (neither:
/// `kz = 2`), `neg` those with `d[kz] < 0` (`kx`, `ky` swapped), and `d[kz]`, `d[kx]`, `d[ky]`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Shear4 {
    pub z0: M32x4,
    pub z1: M32x4,
    pub neg: M32x4,
    pub dz: F32x4,
    pub dx: F32x4,
    pub dy: F32x4,
}

impl Shear4 {
    /// The axes of the directions `d` (SoA).
    #[inline(always)]
    pub(super) fn new(d: [F32x4; 3]) -> Self {
        let [ax, ay, az] = d.map(F32x4::abs);
        // `axes`: kz = 0 if a0 >= a1 && a0 >= a2, else 1 if a1 >= a2, else 2.
        let z0 = ax.cmpge(ay) & ax.cmpge(az);
        let z1 = ay.cmpge(az).andnot(z0);
        let sel = |a: F32x4, b: F32x4, c: F32x4| F32x4::select(z0, a, F32x4::select(z1, b, c));
        // d[kz], d[(kz + 1) % 3], d[(kz + 2) % 3].
        let dz = sel(d[0], d[1], d[2]);
        let n1 = sel(d[1], d[2], d[0]);
        let n2 = sel(d[2], d[0], d[1]);
        let neg = dz.cmplt(F32x4::splat(0.0));
        Self {
            z0,
            z1,
            neg,
            dz,
            dx: F32x4::select(neg, n2, n1),
            dy: F32x4::select(neg, n1, n2),
        }
    }
}

/// The shear of `N` lanes: constants per lane, the dominant axis as two bit masks (bit `i` of
/// `kz0` set: lane `i` has `kz = 0`; of `kz1`: `kz = 1`; neither: `kz = 2`) and the lanes whose
/// `d[kz]` is negative (`kx`, `ky` swapped).
#[derive(Clone, Copy, Debug)]
pub(crate) struct ShearN<const N: usize> {
    pub sx: [f32; N],
    pub sy: [f32; N],
    pub sz: [f32; N],
    pub kz0: u32,
    pub kz1: u32,
    pub neg: u32,
}

impl<const N: usize> ShearN<N> {
    /// The shear of the directions `d` (SoA; `N` a multiple of 4).
    #[inline]
    pub(super) fn new(d: &[[f32; N]; 3]) -> Self {
        let mut s = Self {
            sx: [0.0; N],
            sy: [0.0; N],
            sz: [0.0; N],
            kz0: 0,
            kz1: 0,
            neg: 0,
        };
        let one = F32x4::splat(1.0);
        for c in 0..N / 4 {
            let ld = |x: &[f32; N]| F32x4::new(x[4 * c], x[4 * c + 1], x[4 * c + 2], x[4 * c + 3]);
            let q = Shear4::new([ld(&d[0]), ld(&d[1]), ld(&d[2])]);
            let r = 4 * c..4 * c + 4;
            s.sx[r.clone()].copy_from_slice(&(q.dx / q.dz).to_array());
            s.sy[r.clone()].copy_from_slice(&(q.dy / q.dz).to_array());
            s.sz[r].copy_from_slice(&(one / q.dz).to_array());
            s.kz0 |= q.z0.bitmask() << (4 * c);
            s.kz1 |= q.z1.bitmask() << (4 * c);
            s.neg |= q.neg.bitmask() << (4 * c);
        }
        s
    }

    /// `(kx, ky, kz)` of lane `i`.
    #[inline]
    pub(super) fn axes(&self, i: usize) -> [usize; 3] {
        let kz = if self.kz0 >> i & 1 != 0 {
            0
        } else if self.kz1 >> i & 1 != 0 {
            1
        } else {
            2
        };
        let (kx, ky) = ((kz + 1) % 3, (kz + 2) % 3);
        if self.neg >> i & 1 != 0 {
            [ky, kx, kz]
        } else {
            [kx, ky, kz]
        }
    }

    /// The axes shared by the lanes of `active` (`[0, 1, 2]` when none is set), or `None`
    /// when they differ.
    #[inline]
    pub(super) fn uniform_axes(&self, active: u32) -> Option<[usize; 3]> {
        if active == 0 {
            return Some([0, 1, 2]);
        }
        let same = |m: u32| m & active == 0 || m & active == active;
        let i = active.trailing_zeros() as usize;
        (same(self.kz0) && same(self.kz1) && same(self.neg)).then(|| self.axes(i))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::watertight::RayPre;
    use crate::math::Ray;
    use crate::scene::procedural::Rng;
    use glam::Vec3A;

    /// Directions with ties of |d| between axes, zeros of both signs, huge and tiny values,
    /// infinities and NaN.
    fn nasty(rng: &mut Rng) -> f32 {
        match rng.below(12) {
            0 => 0.0,
            1 => -0.0,
            2 => 1.0,
            3 => -1.0,
            4 => f32::INFINITY,
            5 => f32::NAN,
            6 => 1e-40,
            7 => -3e38,
            _ => rng.range(-2.0, 2.0),
        }
    }

    #[test]
    #[allow(clippy::needless_range_loop)] // lanes index several SoA arrays
    fn shear_lanes_equal_scalar_set_up() {
        let mut rng = Rng::new(91);
        for it in 0..5000 {
            let mut d = [[0.0f32; 16]; 3];
            for i in 0..16 {
                for a in 0..3 {
                    d[a][i] = if it % 2 == 0 {
                        nasty(&mut rng)
                    } else {
                        rng.range(-1.0, 1.0)
                    };
                }
                // Exact ties between two or three axes.
                if rng.below(4) == 0 {
                    let (p, q) = (rng.below(3) as usize, rng.below(3) as usize);
                    d[p][i] = if rng.below(2) == 0 { d[q][i] } else { -d[q][i] };
                }
            }
            let s = ShearN::<16>::new(&d);
            for i in 0..16 {
                let dir = Vec3A::new(d[0][i], d[1][i], d[2][i]);
                let want = RayPre::new(&Ray::new(Vec3A::ZERO, dir));
                let k = s.axes(i);
                assert_eq!(k, [want.kx, want.ky, want.kz], "{dir:?}");
                for (got, w) in [(s.sx[i], want.sx), (s.sy[i], want.sy), (s.sz[i], want.sz)] {
                    assert_eq!(got.to_bits(), w.to_bits(), "{dir:?}");
                }
            }
        }
    }

    #[test]
    #[allow(clippy::needless_range_loop)] // lanes index several SoA arrays
    fn uniform_axes_only_when_active_lanes_agree() {
        let mut d = [[0.0f32; 8]; 3];
        for i in 0..8 {
            d[2][i] = -1.0;
            d[0][i] = 0.1 * i as f32;
        }
        d[0][7] = 5.0; // lane 7: kz = 0
        let s = ShearN::<8>::new(&d);
        assert_eq!(s.uniform_axes(0x7f), Some([1, 0, 2]));
        assert_eq!(s.uniform_axes(0xff), None);
        assert_eq!(s.uniform_axes(0x80), Some([1, 2, 0]));
        assert_eq!(s.uniform_axes(0), Some([0, 1, 2]));
    }
}
