//! Chunks of 16 rays with one origin (a 4×4 block of a tile), for packet traversals: the robust
//! slab test (Barnes 2022 inclusive form, exit scale `1 + 2γ(3)`; see [`super::slab4`]) and the
//! watertight test (Woop, Benthin, Wald, JCGT 2(1), 2013; see [`super::intersect_tri4`]) with the
//! origin subtracted once per box or triangle instead of once per lane.
//!
//! With one origin `o`, `fl(b − o)` is the same number in every lane, so
//! `t = fl(fl(b − o) · (1/d))` and the sheared vertices `fl(v − o)` are bit for bit those of the
//! per-ray kernels ([`Aabb::intersect_ray`], [`intersect_f32`]); the watertight set-up is computed
//! four lanes at a time ([`ShearN`]). ISA: AVX-512F (one register), AVX2 (two), else four
//! [`F32x4`] groups, picked once when a chunk is made ([`Isa::detect`]). A chunk whose active
//! lanes do not share one dominant axis runs the 4-lane kernel [`intersect_tri4`], whose per-lane
//! permutation gives the same bits.
//!
//! [`intersect_f32`]: crate::geom::watertight::intersect_f32

use super::shear::ShearN;
use super::wide::{Isa, TriN};
use super::{intersect_tri4, F32x4, M32x4, RayPre4};
use crate::math::{Aabb, ENTRY_PAD, SLAB_EXIT_SCALE};
use glam::Vec3A;

/// Lanes of a chunk.
pub(crate) const CO_LANES: usize = 16;

/// 16 rays `origin + t·d[i]`, `t ≥ t_min`, in SoA form with their reciprocal directions.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub(crate) struct CoRays16 {
    /// Directions (`d[axis][lane]`).
    pub d: [[f32; 16]; 3],
    /// `1/d` (`1/±0 = ±inf`).
    pub inv_d: [[f32; 16]; 3],
    pub origin: Vec3A,
    pub t_min: f32,
    /// Lanes holding a valid ray (bit `i` = lane `i`).
    pub active: u32,
    /// Checked available when set ([`Isa::detect`]); the kernels rely on it.
    isa: Isa,
}

impl CoRays16 {
    /// Origin and direction of lane `i` (`i < 16`).
    #[inline]
    pub(crate) fn lane_ray(&self, i: usize) -> (Vec3A, Vec3A) {
        let d = &self.d;
        (self.origin, Vec3A::new(d[0][i], d[1][i], d[2][i]))
    }

    /// A chunk with no active lane, on the widest ISA of this CPU.
    pub(crate) fn new() -> Self {
        Self::new_on(Isa::detect())
    }

    /// A chunk with no active lane, on `isa` (or the widest available when this CPU lacks it).
    pub(crate) fn new_on(isa: Isa) -> Self {
        Self {
            d: [[0.0; 16]; 3],
            inv_d: [[0.0; 16]; 3],
            origin: Vec3A::ZERO,
            t_min: 0.0,
            active: 0,
            isa: if isa.is_available() {
                isa
            } else {
                Isa::detect()
            },
        }
    }

    /// Sets the rays `origin + t·dirs[i]`, `t ≥ t_min`, of the lanes in `lanes`; lanes whose
    /// direction is not finite or zero, and all lanes when `origin` or `t_min` is not valid,
    /// are inactive (the tests' form of [`CoRays16::fill_soa`]).
    #[cfg(test)]
    pub(crate) fn fill(&mut self, origin: Vec3A, t_min: f32, dirs: &[Vec3A; 16], lanes: u32) {
        let mut d = [[0.0; 16]; 3];
        for (i, v) in dirs.iter().enumerate() {
            d[0][i] = v.x;
            d[1][i] = v.y;
            d[2][i] = v.z;
        }
        self.fill_soa(origin, t_min, &d, lanes);
    }

    /// Sets the rays `origin + t·d[lane]`, `t ≥ t_min`, of the lanes in `lanes`, the directions
    /// in SoA form (`d[axis][lane]`); lanes whose direction is not finite or zero, and all lanes
    /// when `origin` or `t_min` is not valid, are inactive.
    #[inline]
    pub(crate) fn fill_soa(&mut self, origin: Vec3A, t_min: f32, d: &[[f32; 16]; 3], lanes: u32) {
        let (one, zero) = (F32x4::splat(1.0), F32x4::splat(0.0));
        let mut valid = 0;
        for c in 0..4 {
            let r = 4 * c..4 * c + 4;
            let da = [0, 1, 2].map(|a| quad(&d[a], c));
            let ok = (da[0].is_finite() & da[1].is_finite() & da[2].is_finite())
                .andnot(da[0].cmpeq(zero) & da[1].cmpeq(zero) & da[2].cmpeq(zero));
            for (a, x) in da.iter().enumerate() {
                self.d[a][r.clone()].copy_from_slice(&x.to_array());
                self.inv_d[a][r.clone()].copy_from_slice(&(one / *x).to_array());
            }
            valid |= ok.bitmask() << r.start;
        }
        self.origin = origin;
        self.t_min = t_min;
        let ok = origin.is_finite() && !t_min.is_nan();
        self.active = if ok { valid & lanes } else { 0 };
    }

    /// The lanes whose ray meets `b` within `[t_min, t_max[i] · ENTRY_PAD]` (`t_max` holds the
    /// lanes' closest hits so far, which prune a box only beyond the pad, `docs/bvh.md`): per
    /// lane the hit bit of [`Aabb::intersect_ray`] over that range.
    #[inline]
    pub(crate) fn hits(&self, b: &Aabb, t_max: &[f32; 16]) -> u32 {
        let lo = (b.min - self.origin).to_array();
        let hi = (b.max - self.origin).to_array();
        self.hits_rel(lo, hi, t_max)
    }

    /// [`CoRays16::hits`] of the box with corners `origin + lo`, `origin + hi` (given as the
    /// f32 differences `b − origin`).
    #[inline]
    pub(crate) fn hits_rel(&self, lo: [f32; 3], hi: [f32; 3], t_max: &[f32; 16]) -> u32 {
        #[cfg(all(target_arch = "x86_64", not(feature = "force-scalar")))]
        match self.isa {
            // SAFETY: `isa` came from `Isa::detect`, so the CPU has AVX-512F.
            Isa::Avx512 => return unsafe { x86::avx512::slab(self, lo, hi, t_max) },
            // SAFETY: as above, AVX2.
            Isa::Avx2 => return unsafe { x86::avx2::slab(self, lo, hi, t_max) },
            Isa::Lane4 => {}
        }
        let g = F32x4::splat(SLAB_EXIT_SCALE);
        let mut bits = 0;
        for c in 0..4 {
            let mut t0 = F32x4::splat(self.t_min);
            let mut t1 = quad(t_max, c) * F32x4::splat(ENTRY_PAD);
            for a in 0..3 {
                let inv = quad(&self.inv_d[a], c);
                let ta = F32x4::splat(lo[a]) * inv;
                let tb = F32x4::splat(hi[a]) * inv;
                t0 = ta.max(t0).min(tb.max(t0));
                t1 = (ta * g).min(t1).max((tb * g).min(t1));
            }
            bits |= t0.cmple(t1).bitmask() << (4 * c);
        }
        bits & self.active
    }

    /// The boxes `j` of `children` (bits 0..4), given as SoA differences (`lo[axis][j]`,
    /// `hi[axis][j]`, corners minus the origin), that some active lane meets: bit `j` set when
    /// [`CoRays16::hits_rel`] of box `j` is not 0.
    #[inline]
    pub(crate) fn meets4(
        &self,
        lo: &[[f32; 4]; 3],
        hi: &[[f32; 4]; 3],
        children: u32,
        t_max: &[f32; 16],
    ) -> u32 {
        #[cfg(all(target_arch = "x86_64", not(feature = "force-scalar")))]
        match self.isa {
            // SAFETY: `isa` came from `Isa::detect`, so the CPU has AVX-512F.
            Isa::Avx512 => return unsafe { x86::avx512::meets4(self, lo, hi, children, t_max) },
            // SAFETY: as above, AVX2.
            Isa::Avx2 => return unsafe { x86::avx2::meets4(self, lo, hi, children, t_max) },
            Isa::Lane4 => {}
        }
        let pick = |x: &[[f32; 4]; 3], j: usize| [x[0][j], x[1][j], x[2][j]];
        (0..4)
            .filter(|&j| children >> j & 1 != 0)
            .filter(|&j| self.hits_rel(pick(lo, j), pick(hi, j), t_max) != 0)
            .fold(0, |m, j| m | 1 << j)
    }
}

/// Lanes `4c .. 4c + 4` of `x`.
#[inline(always)]
fn quad(x: &[f32; 16], c: usize) -> F32x4 {
    F32x4::new(x[4 * c], x[4 * c + 1], x[4 * c + 2], x[4 * c + 3])
}

/// The watertight set-up of a [`CoRays16`]: per lane exactly
/// [`RayPre::new`](crate::geom::watertight::RayPre::new).
#[derive(Clone, Copy, Debug)]
pub(crate) struct CoPre16 {
    shear: ShearN<16>,
    /// `(kx, ky, kz)` shared by the active lanes (`None`: mixed).
    perm: Option<[usize; 3]>,
    origin: Vec3A,
    t_min: f32,
    active: u32,
    isa: Isa,
    /// The wide kernels apply (one permutation, a wide ISA); otherwise `quads` hold the set-up.
    wide: bool,
    quads: [RayPre4; 4],
}

impl CoPre16 {
    /// A set-up with no active lane.
    pub(crate) fn new() -> Self {
        let mut p = Self {
            shear: ShearN::new(&[[1.0; 16]; 3]),
            perm: None,
            origin: Vec3A::ZERO,
            t_min: 0.0,
            active: 0,
            isa: Isa::Lane4,
            wide: false,
            quads: [RayPre4::default(); 4],
        };
        p.set(&CoRays16::new());
        p
    }

    /// Sets up the lanes of `r`, in place (the 4-lane set-up only when it is needed).
    #[inline]
    pub(crate) fn set(&mut self, r: &CoRays16) {
        self.shear = ShearN::new(&r.d);
        self.perm = self.shear.uniform_axes(r.active);
        self.origin = r.origin;
        self.t_min = r.t_min;
        self.active = r.active;
        self.isa = r.isa;
        self.wide = self.perm.is_some() && r.isa != Isa::Lane4;
        if !self.wide {
            let o = [0, 1, 2].map(|a| F32x4::splat(r.origin[a]));
            for (c, q) in self.quads.iter_mut().enumerate() {
                let d = [0, 1, 2].map(|a| quad(&r.d[a], c));
                let act = M32x4::from_bits(r.active >> (4 * c) & 0xf);
                *q = RayPre4::from_soa(o, d, F32x4::splat(r.t_min), act);
            }
        }
    }

    /// The lanes of `lanes` (among the active ones) that hit the triangle `v0 v1 v2` within
    /// `[t_min, t_max[i]]`, with `t, u, v` in `out` (unspecified in the other lanes): per lane
    /// bit for bit [`intersect_f32`](crate::geom::watertight::intersect_f32).
    #[inline]
    pub(crate) fn tri(
        &self,
        [v0, v1, v2]: [Vec3A; 3],
        t_max: &[f32; 16],
        lanes: u32,
        out: &mut TriN<16>,
    ) -> u32 {
        #[cfg(all(target_arch = "x86_64", not(feature = "force-scalar")))]
        if let (true, Some(k)) = (self.wide, self.perm) {
            use std::arch::x86_64::__m128;
            let v = [v0, v1, v2].map(|x| __m128::from(x - self.origin));
            let lanes = lanes & self.active;
            out.hit = match self.isa {
                // SAFETY: `isa` came from `Isa::detect`, so the CPU has AVX-512F.
                Isa::Avx512 => unsafe { x86::avx512::tri(self, v, k, t_max, lanes, out) },
                // SAFETY: as above, AVX2 (`wide` excludes `Lane4`).
                _ => unsafe { x86::avx2::tri(self, v, k, t_max, lanes, out) },
            };
            return out.hit;
        }
        let mut bits = 0;
        let none = F32x4::splat(f32::NEG_INFINITY);
        for (c, q) in self.quads.iter().enumerate() {
            let r = 4 * c..4 * c + 4;
            let tm = F32x4::select(M32x4::from_bits(lanes >> r.start), quad(t_max, c), none);
            let (h, t, u, v) = intersect_tri4(q, v0, v1, v2, tm);
            bits |= h.bitmask() << r.start;
            out.t[r.clone()].copy_from_slice(&t.to_array());
            out.u[r.clone()].copy_from_slice(&u.to_array());
            out.v[r].copy_from_slice(&v.to_array());
        }
        out.hit = bits;
        bits
    }
}

#[cfg(all(target_arch = "x86_64", not(feature = "force-scalar")))]
mod x86 {
    //! The AVX2 and AVX-512F kernels of [`CoRays16::hits`] and [`CoPre16::tri`], one body per
    //! ISA over the helpers of `super::super::wide::x86` (as the wide kernels).

    macro_rules! co_kernels {
        ($feat:literal) => {
            use super::super::{CoPre16, CoRays16};
            use crate::math::{ENTRY_PAD, SLAB_EXIT_SCALE};
            use crate::simd::wide::TriN;

            /// The slab test of [`CoRays16::hits`] on `W` lanes at a time; `lo`, `hi` are the
            /// box's corners minus the origin.
            #[target_feature(enable = $feat)]
            pub(in crate::simd) fn slab(
                r: &CoRays16,
                lo: [f32; 3],
                hi: [f32; 3],
                t_max: &[f32; 16],
            ) -> u32 {
                let mut bits = 0u32;
                let mut c = 0;
                while c + W <= 16 {
                    let inv = [
                        ld(&r.inv_d[0][c..c + W]),
                        ld(&r.inv_d[1][c..c + W]),
                        ld(&r.inv_d[2][c..c + W]),
                    ];
                    let t1 = mul(ld(&t_max[c..c + W]), splat(ENTRY_PAD));
                    bits |= box_core(&inv, splat(r.t_min), t1, lo, hi) << c;
                    c += W;
                }
                bits & r.active
            }

            /// The slab test of `W` lanes (reciprocal directions `inv`) against one box given
            /// as `lo`, `hi` = corners minus the origin: the hit bits.
            #[inline]
            #[target_feature(enable = $feat)]
            fn box_core(inv: &[V; 3], t_min: V, t_max: V, lo: [f32; 3], hi: [f32; 3]) -> u32 {
                let g = splat(SLAB_EXIT_SCALE);
                let (mut t0, mut t1) = (t_min, t_max);
                for a in 0..3 {
                    let ta = mul(splat(lo[a]), inv[a]);
                    let tb = mul(splat(hi[a]), inv[a]);
                    t0 = min(max(ta, t0), max(tb, t0));
                    t1 = max(min(mul(ta, g), t1), min(mul(tb, g), t1));
                }
                le(t0, t1)
            }

            /// [`CoRays16::meets4`] on `W` lanes at a time: the loads of `1/d` and `t_max`
            /// shared by the boxes.
            #[target_feature(enable = $feat)]
            pub(in crate::simd) fn meets4(
                r: &CoRays16,
                lo: &[[f32; 4]; 3],
                hi: &[[f32; 4]; 3],
                children: u32,
                t_max: &[f32; 16],
            ) -> u32 {
                let mut out = 0u32;
                let mut c = 0;
                while c + W <= 16 {
                    let inv = [
                        ld(&r.inv_d[0][c..c + W]),
                        ld(&r.inv_d[1][c..c + W]),
                        ld(&r.inv_d[2][c..c + W]),
                    ];
                    let t1 = mul(ld(&t_max[c..c + W]), splat(ENTRY_PAD));
                    let t0 = splat(r.t_min);
                    let active = r.active >> c;
                    let mut m = children & 0xf & !out;
                    while m != 0 {
                        let j = m.trailing_zeros() as usize;
                        m &= m - 1;
                        let pick = [lo[0][j], lo[1][j], lo[2][j]];
                        let pick_hi = [hi[0][j], hi[1][j], hi[2][j]];
                        let h = box_core(&inv, t0, t1, pick, pick_hi) & active & LANE_BITS;
                        out |= ((h != 0) as u32) << j;
                    }
                    c += W;
                }
                out
            }

            /// The watertight test of [`CoPre16::tri`] on `W` lanes at a time; `v` are the
            /// vertices minus the origin, `k` the chunk's (kx, ky, kz).
            #[target_feature(enable = $feat)]
            pub(in crate::simd) fn tri(
                p: &CoPre16,
                v: [std::arch::x86_64::__m128; 3],
                k: [usize; 3],
                t_max: &[f32; 16],
                lanes: u32,
                out: &mut TriN<16>,
            ) -> u32 {
                // Written out: a closure would not inherit the target feature.
                let rel = [
                    [comp(v[0], k[0]), comp(v[0], k[1]), comp(v[0], k[2])],
                    [comp(v[1], k[0]), comp(v[1], k[1]), comp(v[1], k[2])],
                    [comp(v[2], k[0]), comp(v[2], k[1]), comp(v[2], k[2])],
                ];
                let mut bits = 0u32;
                let mut c = 0;
                while c + W <= 16 {
                    let act = (lanes >> c) & LANE_BITS;
                    if act != 0 {
                        let shear = [
                            ld(&p.shear.sx[c..c + W]),
                            ld(&p.shear.sy[c..c + W]),
                            ld(&p.shear.sz[c..c + W]),
                        ];
                        let t_min = splat(p.t_min);
                        let (ok, t, bu, bv) =
                            tri_core(rel, shear, t_min, ld(&t_max[c..c + W]), act);
                        if ok != 0 {
                            st(t, &mut out.t[c..c + W]);
                            st(bu, &mut out.u[c..c + W]);
                            st(bv, &mut out.v[c..c + W]);
                            bits |= ok << c;
                        }
                    }
                    c += W;
                }
                bits
            }
        };
    }

    pub(super) mod avx2 {
        use crate::simd::wide::x86::avx2::*;
        use std::arch::x86_64::*;

        /// Component `k` (< 3) of `v` in every lane.
        #[inline]
        #[target_feature(enable = "avx2")]
        fn comp(v: __m128, k: usize) -> V {
            _mm256_permutevar8x32_ps(_mm256_castps128_ps256(v), _mm256_set1_epi32(k as i32))
        }

        co_kernels!("avx2");
    }

    pub(super) mod avx512 {
        use crate::simd::wide::x86::avx512::*;
        use std::arch::x86_64::*;

        /// Component `k` (< 3) of `v` in every lane.
        #[inline]
        #[target_feature(enable = "avx512f")]
        fn comp(v: __m128, k: usize) -> V {
            _mm512_permutexvar_ps(_mm512_set1_epi32(k as i32), _mm512_castps128_ps512(v))
        }

        co_kernels!("avx512f");
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::watertight::{intersect_f32, RayPre};
    use crate::math::Ray;
    use crate::scene::procedural::Rng;

    /// A direction component: mostly coherent around `base`, with zeros of both signs.
    fn comp(rng: &mut Rng, base: f32) -> f32 {
        match rng.below(10) {
            0 => 0.0,
            1 => -0.0,
            2 => rng.range(-1.0, 1.0),
            _ => base + rng.range(-0.1, 0.1),
        }
    }

    /// A chunk on `isa` from `origin` through random targets around `aim` (triangle vertices,
    /// edge points and random points, so the f64 fallback and shared edges are met), with
    /// random inactive lanes and invalid directions.
    fn chunk(rng: &mut Rng, isa: Isa, origin: Vec3A, aim: &[Vec3A; 3]) -> (CoRays16, [Vec3A; 16]) {
        let base = rng.unit_vec();
        let dirs: [Vec3A; 16] = std::array::from_fn(|_| match rng.below(8) {
            0 => Vec3A::new(comp(rng, base.x), comp(rng, base.y), comp(rng, base.z)),
            1 => aim[rng.below(3) as usize] - origin,
            2 => {
                let (a, b) = (aim[rng.below(3) as usize], aim[rng.below(3) as usize]);
                a + (b - a) * rng.f32() - origin
            }
            3 if rng.below(8) == 0 => Vec3A::new(f32::NAN, 0.0, 1.0),
            3 if rng.below(8) == 0 => Vec3A::ZERO,
            _ => {
                let w = [rng.f32(), rng.f32(), rng.f32()];
                let s = w[0] + w[1] + w[2] + 1e-3;
                (aim[0] * w[0] + aim[1] * w[1] + aim[2] * w[2]) / s - origin
            }
        });
        let mut r = CoRays16::new_on(isa);
        let lanes = rng.below(1 << 16) as u32 | if rng.below(2) == 0 { 0xffff } else { 0 };
        let t_min = if rng.below(4) == 0 { 0.5 } else { 0.0 };
        r.fill(origin, t_min, &dirs, lanes);
        (r, dirs)
    }

    fn lane_ray(r: &CoRays16, dirs: &[Vec3A; 16], i: usize, t_max: f32) -> Ray {
        Ray::new(r.origin, dirs[i]).with_range(r.t_min, t_max)
    }

    fn point(rng: &mut Rng) -> Vec3A {
        if rng.below(3) == 0 {
            Vec3A::new(
                rng.below(5) as f32 - 2.0,
                rng.below(5) as f32 - 2.0,
                rng.below(5) as f32 - 2.0,
            )
        } else {
            Vec3A::new(
                rng.range(-2.0, 2.0),
                rng.range(-2.0, 2.0),
                rng.range(-2.0, 2.0),
            )
        }
    }

    fn random_box(rng: &mut Rng) -> Aabb {
        let (a, b) = (point(rng), point(rng));
        let (mut lo, mut hi) = (a.min(b), a.max(b));
        if rng.below(4) == 0 {
            let k = rng.below(3) as usize;
            hi[k] = lo[k]; // flat
        }
        if rng.below(8) == 0 {
            lo = Vec3A::ZERO.min(lo); // through the origin's planes
            hi = Vec3A::ZERO.max(hi);
        }
        Aabb::new(lo, hi)
    }

    /// `hits` equals the scalar slab test lane by lane, and `tri` the scalar watertight test
    /// bit for bit, on every ISA this CPU has (the 4-lane path included), for uniform and mixed
    /// dominant axes.
    #[test]
    #[allow(clippy::needless_range_loop)] // lanes index several SoA arrays
    fn chunk_kernels_equal_scalar_kernels_on_every_isa() {
        for isa in Isa::available() {
            let mut rng = Rng::new(0xc0 + isa as u64);
            let (mut tri_hits, mut mixed, mut uniform) = (0, 0, 0);
            for it in 0..6000 {
                let tri = [point(&mut rng), point(&mut rng), point(&mut rng)];
                let origin = match it % 3 {
                    0 => Vec3A::new(0.5, 0.25, 6.0),
                    1 => point(&mut rng) * 3.0,
                    _ => Vec3A::new(rng.below(5) as f32 - 2.0, 1.0, 5.0),
                };
                let (r, dirs) = chunk(&mut rng, isa, origin, &tri);
                let t_max: [f32; 16] = std::array::from_fn(|_| match rng.below(4) {
                    0 => rng.range(0.0, 8.0),
                    1 => f32::NEG_INFINITY,
                    _ => f32::INFINITY,
                });
                let b = random_box(&mut rng);
                let m = r.hits(&b, &t_max);
                for i in 0..16 {
                    let want = r.active >> i & 1 != 0
                        && b.intersect_ray(&lane_ray(&r, &dirs, i, t_max[i] * ENTRY_PAD))
                            .is_some();
                    assert_eq!(m >> i & 1 != 0, want, "{isa:?} lane {i} {b:?}");
                }
                // Four boxes at once: the boxes some lane meets.
                let boxes: [Aabb; 4] = std::array::from_fn(|_| random_box(&mut rng));
                let rel = |f: fn(&Aabb) -> Vec3A| {
                    [0, 1, 2].map(|a| boxes.map(|b| f(&b)[a] - r.origin[a]))
                };
                let (lo, hi) = (rel(|b| b.min), rel(|b| b.max));
                let children = rng.below(16) as u32;
                let met = r.meets4(&lo, &hi, children, &t_max);
                for (j, b) in boxes.iter().enumerate() {
                    let want = children >> j & 1 != 0 && r.hits(b, &t_max) != 0;
                    assert_eq!(met >> j & 1 != 0, want, "{isa:?} box {j}");
                }
                let mut p = CoPre16::new();
                p.set(&r);
                if p.perm.is_some() {
                    uniform += 1;
                } else {
                    mixed += 1;
                }
                let lanes = rng.below(1 << 16) as u32 | 0xff00;
                let mut out = TriN {
                    hit: 0,
                    t: [0.0; 16],
                    u: [0.0; 16],
                    v: [0.0; 16],
                };
                let h = p.tri(tri, &t_max, lanes, &mut out);
                for i in 0..16 {
                    let want = ((r.active & lanes) >> i & 1 != 0)
                        .then(|| {
                            let pre = RayPre::new(&lane_ray(&r, &dirs, i, t_max[i]));
                            intersect_f32(&pre, tri[0], tri[1], tri[2])
                        })
                        .flatten();
                    match want {
                        Some(w) => {
                            tri_hits += 1;
                            assert!(h >> i & 1 != 0, "{isa:?} lane {i}: missed");
                            let got = [out.t[i], out.u[i], out.v[i]].map(f32::to_bits);
                            assert_eq!(got, [w.t, w.u, w.v].map(f32::to_bits), "{isa:?}");
                        }
                        None => assert_eq!(h >> i & 1, 0, "{isa:?} lane {i}: false hit"),
                    }
                }
            }
            assert!(
                tri_hits > 5000 && mixed > 100 && uniform > 100,
                "{tri_hits} {mixed}"
            );
        }
    }
}
