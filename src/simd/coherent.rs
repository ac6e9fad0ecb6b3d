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
use super::{dirs_soa, intersect_tri4, F32x4, M32x4, RayPre4};
use crate::math::{Aabb, SLAB_EXIT_SCALE};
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
    /// A chunk with no active lane.
    pub fn new() -> Self {
        Self {
            d: [[0.0; 16]; 3],
            inv_d: [[0.0; 16]; 3],
            origin: Vec3A::ZERO,
            t_min: 0.0,
            active: 0,
            isa: Isa::detect(),
        }
    }

    /// Sets the rays `origin + t·dirs[i]`, `t ≥ t_min`, of the lanes in `lanes`; lanes whose
    /// direction is not finite or zero, and all lanes when `origin` or `t_min` is not valid,
    /// are inactive.
    #[inline]
    pub fn fill(&mut self, origin: Vec3A, t_min: f32, dirs: &[Vec3A; 16], lanes: u32) {
        let one = F32x4::splat(1.0);
        let mut valid = 0;
        for (g, q) in dirs.chunks_exact(4).enumerate() {
            let q: &[Vec3A; 4] = q.try_into().unwrap_or(&[Vec3A::ZERO; 4]);
            let (d, ok) = dirs_soa(q);
            let r = 4 * g..4 * g + 4;
            for a in 0..3 {
                self.d[a][r.clone()].copy_from_slice(&d[a].to_array());
                self.inv_d[a][r.clone()].copy_from_slice(&(one / d[a]).to_array());
            }
            valid |= ok.bitmask() << r.start;
        }
        self.origin = origin;
        self.t_min = t_min;
        let ok = origin.is_finite() && !t_min.is_nan();
        self.active = if ok { valid & lanes } else { 0 };
    }

    /// The lanes whose ray meets `b` within `[t_min, t_max[i]]`: per lane the hit bit of
    /// [`Aabb::intersect_ray`] (and of [`super::slab_n`]).
    #[inline]
    pub fn hits(&self, b: &Aabb, t_max: &[f32; 16]) -> u32 {
        let lo = (b.min - self.origin).to_array();
        let hi = (b.max - self.origin).to_array();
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
            let r = 4 * c..4 * c + 4;
            let mut t0 = F32x4::splat(self.t_min);
            let mut t1 = quad(t_max, c);
            for a in 0..3 {
                let inv = quad(&self.inv_d[a], c);
                let ta = F32x4::splat(lo[a]) * inv;
                let tb = F32x4::splat(hi[a]) * inv;
                t0 = ta.max(t0).min(tb.max(t0));
                t1 = (ta * g).min(t1).max((tb * g).min(t1));
            }
            bits |= t0.cmple(t1).bitmask() << r.start;
        }
        bits & self.active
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
    pub fn new() -> Self {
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
    pub fn set(&mut self, r: &CoRays16) {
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
    pub fn tri(
        &self,
        [v0, v1, v2]: [Vec3A; 3],
        t_max: &[f32; 16],
        lanes: u32,
        out: &mut TriN<16>,
    ) -> u32 {
        #[cfg(all(target_arch = "x86_64", not(feature = "force-scalar")))]
        if let (true, Some(k)) = (self.wide, self.perm) {
            let rel = |v: Vec3A| {
                let w = (v - self.origin).to_array();
                [w[k[0]], w[k[1]], w[k[2]]]
            };
            let v = [rel(v0), rel(v1), rel(v2)];
            let lanes = lanes & self.active;
            out.hit = match self.isa {
                // SAFETY: `isa` came from `Isa::detect`, so the CPU has AVX-512F.
                Isa::Avx512 => unsafe { x86::avx512::tri(self, v, t_max, lanes, out) },
                // SAFETY: as above, AVX2 (`wide` excludes `Lane4`).
                _ => unsafe { x86::avx2::tri(self, v, t_max, lanes, out) },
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
            use crate::math::SLAB_EXIT_SCALE;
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
                let g = splat(SLAB_EXIT_SCALE);
                let mut bits = 0u32;
                let mut c = 0;
                while c + W <= 16 {
                    let mut t0 = splat(r.t_min);
                    let mut t1 = ld(&t_max[c..c + W]);
                    for a in 0..3 {
                        let inv = ld(&r.inv_d[a][c..c + W]);
                        let ta = mul(splat(lo[a]), inv);
                        let tb = mul(splat(hi[a]), inv);
                        t0 = min(max(ta, t0), max(tb, t0));
                        t1 = max(min(mul(ta, g), t1), min(mul(tb, g), t1));
                    }
                    bits |= le(t0, t1) << c;
                    c += W;
                }
                bits & r.active
            }

            /// The watertight test of [`CoPre16::tri`] on `W` lanes at a time; `v` are the
            /// vertices minus the origin, permuted to the chunk's (kx, ky, kz).
            #[target_feature(enable = $feat)]
            pub(in crate::simd) fn tri(
                p: &CoPre16,
                v: [[f32; 3]; 3],
                t_max: &[f32; 16],
                lanes: u32,
                out: &mut TriN<16>,
            ) -> u32 {
                // Written out: a closure would not inherit the target feature.
                let rel = [
                    [splat(v[0][0]), splat(v[0][1]), splat(v[0][2])],
                    [splat(v[1][0]), splat(v[1][1]), splat(v[1][2])],
                    [splat(v[2][0]), splat(v[2][1]), splat(v[2][2])],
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
        co_kernels!("avx2");
    }

    pub(super) mod avx512 {
        use crate::simd::wide::x86::avx512::*;
        co_kernels!("avx512f");
    }
}
