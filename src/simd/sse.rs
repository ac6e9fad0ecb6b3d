//! SSE2 implementation of the 4-lane types (the x86_64 baseline, so no run-time check is
//! needed). `select` uses `blendvps` when the crate is compiled with SSE4.1 enabled
//! (`-C target-feature=+sse4.1` or a `target-cpu` that has it) and `and/andnot/or` otherwise;
//! both give identical bits. Semantics are those of [`super::scalar`], bit for bit.
// On Rust >= 1.87 value-only intrinsics are safe where their feature is statically enabled;
// the `unsafe` blocks keep older compilers happy.
#![allow(unused_unsafe)]

use std::arch::x86_64::*;
use std::ops::{Add, BitAnd, BitOr, BitXor, Div, Mul, Neg, Not, Sub};

/// Four f32 lanes in one SSE register. Semantics: [`super::scalar::F32x4`].
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub struct F32x4(pub(crate) __m128);

/// Four lane masks (all-ones / all-zeros lanes) in one SSE register.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub struct M32x4(pub(crate) __m128);

macro_rules! sse {
    ($e:expr) => {
        // SAFETY: SSE and SSE2 are part of the x86_64 baseline, so these value-only intrinsics
        // are always available; none of them touches memory.
        unsafe { $e }
    };
}

impl Default for F32x4 {
    #[inline(always)]
    fn default() -> Self {
        Self::splat(0.0)
    }
}

impl PartialEq for F32x4 {
    fn eq(&self, o: &Self) -> bool {
        self.to_array() == o.to_array()
    }
}

impl F32x4 {
    /// All lanes `x`.
    #[inline(always)]
    pub fn splat(x: f32) -> Self {
        Self(sse!(_mm_set1_ps(x)))
    }
    /// Lanes `a, b, c, d`.
    #[inline(always)]
    pub fn new(a: f32, b: f32, c: f32, d: f32) -> Self {
        Self(sse!(_mm_setr_ps(a, b, c, d)))
    }
    /// Lanes from an array.
    #[inline(always)]
    pub fn from_array(a: [f32; 4]) -> Self {
        Self::new(a[0], a[1], a[2], a[3])
    }
    /// Lanes as an array.
    #[inline(always)]
    pub fn to_array(self) -> [f32; 4] {
        let mut out = [0.0f32; 4];
        // SAFETY: `out` is a valid, writable [f32; 4]; `storeu` has no alignment requirement.
        unsafe { _mm_storeu_ps(out.as_mut_ptr(), self.0) };
        out
    }
    /// Lane `i` (`i < 4`).
    #[inline(always)]
    pub fn lane(self, i: usize) -> f32 {
        self.to_array()[i]
    }
    /// `if a < b { a } else { b }` per lane (`minps`).
    #[inline(always)]
    pub fn min(self, b: Self) -> Self {
        Self(sse!(_mm_min_ps(self.0, b.0)))
    }
    /// `if a > b { a } else { b }` per lane (`maxps`).
    #[inline(always)]
    pub fn max(self, b: Self) -> Self {
        Self(sse!(_mm_max_ps(self.0, b.0)))
    }
    /// `|x|`.
    #[inline(always)]
    pub fn abs(self) -> Self {
        Self(sse!(_mm_and_ps(
            self.0,
            _mm_castsi128_ps(_mm_set1_epi32(0x7fff_ffff))
        )))
    }
    /// `a < b` per lane.
    #[inline(always)]
    pub fn cmplt(self, b: Self) -> M32x4 {
        M32x4(sse!(_mm_cmplt_ps(self.0, b.0)))
    }
    /// `a <= b` per lane.
    #[inline(always)]
    pub fn cmple(self, b: Self) -> M32x4 {
        M32x4(sse!(_mm_cmple_ps(self.0, b.0)))
    }
    /// `a > b` per lane.
    #[inline(always)]
    pub fn cmpgt(self, b: Self) -> M32x4 {
        M32x4(sse!(_mm_cmpgt_ps(self.0, b.0)))
    }
    /// `a >= b` per lane.
    #[inline(always)]
    pub fn cmpge(self, b: Self) -> M32x4 {
        M32x4(sse!(_mm_cmpge_ps(self.0, b.0)))
    }
    /// `a == b` per lane.
    #[inline(always)]
    pub fn cmpeq(self, b: Self) -> M32x4 {
        M32x4(sse!(_mm_cmpeq_ps(self.0, b.0)))
    }
    /// `a != b` per lane (true with NaN).
    #[inline(always)]
    pub fn cmpne(self, b: Self) -> M32x4 {
        M32x4(sse!(_mm_cmpneq_ps(self.0, b.0)))
    }
    /// `|x| < inf` per lane.
    #[inline(always)]
    pub fn is_finite(self) -> M32x4 {
        self.abs().cmplt(Self::splat(f32::INFINITY))
    }
    /// Lanes whose sign bit is set.
    #[inline(always)]
    pub fn sign_mask(self) -> M32x4 {
        M32x4(sse!(_mm_castsi128_ps(_mm_srai_epi32(
            _mm_castps_si128(self.0),
            31
        ))))
    }
    /// Per lane: `a` where `m` is set, else `b`.
    #[inline(always)]
    pub fn select(m: M32x4, a: Self, b: Self) -> Self {
        #[cfg(target_feature = "sse4.1")]
        {
            Self(sse!(_mm_blendv_ps(b.0, a.0, m.0)))
        }
        #[cfg(not(target_feature = "sse4.1"))]
        {
            Self(sse!(_mm_or_ps(
                _mm_and_ps(m.0, a.0),
                _mm_andnot_ps(m.0, b.0)
            )))
        }
    }
    /// `min(min(l0, l1), min(l2, l3))`.
    #[inline(always)]
    pub fn hmin(self) -> f32 {
        sse!({
            let t = _mm_min_ps(self.0, _mm_shuffle_ps::<0b10_11_00_01>(self.0, self.0));
            let t = _mm_min_ps(t, _mm_shuffle_ps::<0b01_00_11_10>(t, t));
            _mm_cvtss_f32(t)
        })
    }
    /// `max(max(l0, l1), max(l2, l3))`.
    #[inline(always)]
    pub fn hmax(self) -> f32 {
        sse!({
            let t = _mm_max_ps(self.0, _mm_shuffle_ps::<0b10_11_00_01>(self.0, self.0));
            let t = _mm_max_ps(t, _mm_shuffle_ps::<0b01_00_11_10>(t, t));
            _mm_cvtss_f32(t)
        })
    }
    /// `v.x, v.y, v.z` in lanes 0–2, lane 3 zero.
    #[inline(always)]
    pub fn from_vec3a(v: glam::Vec3A) -> Self {
        let m: __m128 = v.into();
        // All-ones bits in lanes 0–2, zero in lane 3.
        let keep = sse!(_mm_castsi128_ps(_mm_setr_epi32(-1, -1, -1, 0)));
        Self(sse!(_mm_and_ps(m, keep)))
    }
    /// Each lane truncated toward zero to an i32 (`cvttps2dq`); NaN lanes and lanes outside
    /// `(−2³¹, 2³¹)` give `i32::MIN`.
    #[inline(always)]
    pub fn trunc_i32(self) -> [i32; 4] {
        let v = sse!(_mm_cvttps_epi32(self.0));
        let mut out = [0i32; 4];
        // SAFETY: `out` is a valid, writable 16-byte buffer; `storeu` has no alignment need.
        unsafe { _mm_storeu_si128(out.as_mut_ptr().cast(), v) };
        out
    }
}

macro_rules! binop {
    ($tr:ident, $f:ident, $intr:ident) => {
        impl $tr for F32x4 {
            type Output = F32x4;
            #[inline(always)]
            fn $f(self, o: F32x4) -> F32x4 {
                F32x4(sse!($intr(self.0, o.0)))
            }
        }
    };
}
binop!(Add, add, _mm_add_ps);
binop!(Sub, sub, _mm_sub_ps);
binop!(Mul, mul, _mm_mul_ps);
binop!(Div, div, _mm_div_ps);

impl Neg for F32x4 {
    type Output = F32x4;
    #[inline(always)]
    fn neg(self) -> F32x4 {
        F32x4(sse!(_mm_xor_ps(self.0, _mm_set1_ps(-0.0))))
    }
}

impl Default for M32x4 {
    #[inline(always)]
    fn default() -> Self {
        Self::splat(false)
    }
}

impl PartialEq for M32x4 {
    fn eq(&self, o: &Self) -> bool {
        self.bitmask() == o.bitmask()
    }
}
impl Eq for M32x4 {}

impl M32x4 {
    /// All lanes `b`.
    #[inline(always)]
    pub fn splat(b: bool) -> Self {
        Self(sse!(_mm_castsi128_ps(_mm_set1_epi32(-(b as i32)))))
    }
    /// Lanes from booleans.
    #[inline(always)]
    pub fn from_array(b: [bool; 4]) -> Self {
        Self(sse!(_mm_castsi128_ps(_mm_setr_epi32(
            -(b[0] as i32),
            -(b[1] as i32),
            -(b[2] as i32),
            -(b[3] as i32)
        ))))
    }
    /// Lanes from the low four bits of `bits` (bit `i` = lane `i`; the inverse of `bitmask`).
    #[inline(always)]
    pub fn from_bits(bits: u32) -> Self {
        // Broadcast, keep bit `i` in lane `i`, compare: three instructions, no lane inserts.
        sse!({
            let lane_bit = _mm_setr_epi32(1, 2, 4, 8);
            let b = _mm_and_si128(_mm_set1_epi32(bits as i32), lane_bit);
            Self(_mm_castsi128_ps(_mm_cmpeq_epi32(b, lane_bit)))
        })
    }
    /// Lanes as booleans.
    #[inline(always)]
    pub fn to_array(self) -> [bool; 4] {
        let m = self.bitmask();
        [m & 1 != 0, m & 2 != 0, m & 4 != 0, m & 8 != 0]
    }
    /// Lane `i` (`i < 4`).
    #[inline(always)]
    pub fn lane(self, i: usize) -> bool {
        self.bitmask() >> i & 1 != 0
    }
    /// Bit `i` set when lane `i` is set (`movmskps`).
    #[inline(always)]
    pub fn bitmask(self) -> u32 {
        sse!(_mm_movemask_ps(self.0)) as u32
    }
    /// True when some lane is set.
    #[inline(always)]
    pub fn any(self) -> bool {
        self.bitmask() != 0
    }
    /// True when every lane is set.
    #[inline(always)]
    pub fn all(self) -> bool {
        self.bitmask() == 0xf
    }
    /// True when no lane is set.
    #[inline(always)]
    pub fn none(self) -> bool {
        self.bitmask() == 0
    }
    /// `self & !other`.
    #[inline(always)]
    pub fn andnot(self, other: Self) -> Self {
        Self(sse!(_mm_andnot_ps(other.0, self.0)))
    }
}

macro_rules! maskop {
    ($tr:ident, $f:ident, $intr:ident) => {
        impl $tr for M32x4 {
            type Output = M32x4;
            #[inline(always)]
            fn $f(self, o: M32x4) -> M32x4 {
                M32x4(sse!($intr(self.0, o.0)))
            }
        }
    };
}
maskop!(BitAnd, bitand, _mm_and_ps);
maskop!(BitOr, bitor, _mm_or_ps);
maskop!(BitXor, bitxor, _mm_xor_ps);

impl Not for M32x4 {
    type Output = M32x4;
    #[inline(always)]
    fn not(self) -> M32x4 {
        M32x4(sse!(_mm_xor_ps(
            self.0,
            _mm_castsi128_ps(_mm_set1_epi32(-1))
        )))
    }
}
