//! NEON implementation of the 4-lane types (aarch64 baseline, no run-time check). NEON's own
//! `vminq/vmaxq` propagate NaN, so `min`/`max` are built from a compare and a bit select to
//! keep the SSE semantics of [`super::scalar`] bit for bit.
#![allow(unused_unsafe)]

use std::arch::aarch64::*;
use std::ops::{Add, BitAnd, BitOr, BitXor, Div, Mul, Neg, Not, Sub};

/// Four f32 lanes in one NEON register. Semantics: [`super::scalar::F32x4`].
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub struct F32x4(pub(crate) float32x4_t);

/// Four lane masks (all-ones / all-zeros lanes).
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub struct M32x4(pub(crate) uint32x4_t);

macro_rules! neon {
    ($e:expr) => {
        // SAFETY: NEON is part of the aarch64 baseline; these intrinsics touch no memory.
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
        Self(neon!(vdupq_n_f32(x)))
    }
    /// Lanes `a, b, c, d`.
    #[inline(always)]
    pub fn new(a: f32, b: f32, c: f32, d: f32) -> Self {
        Self::from_array([a, b, c, d])
    }
    /// Lanes from an array.
    #[inline(always)]
    pub fn from_array(a: [f32; 4]) -> Self {
        // SAFETY: `a` is a valid [f32; 4]; `vld1q_f32` needs only element alignment.
        Self(unsafe { vld1q_f32(a.as_ptr()) })
    }
    /// Lanes as an array.
    #[inline(always)]
    pub fn to_array(self) -> [f32; 4] {
        let mut out = [0.0f32; 4];
        // SAFETY: `out` is a valid, writable [f32; 4].
        unsafe { vst1q_f32(out.as_mut_ptr(), self.0) };
        out
    }
    /// Lane `i` (`i < 4`).
    #[inline(always)]
    pub fn lane(self, i: usize) -> f32 {
        self.to_array()[i]
    }
    /// `if a < b { a } else { b }` per lane.
    #[inline(always)]
    pub fn min(self, b: Self) -> Self {
        Self(neon!(vbslq_f32(vcltq_f32(self.0, b.0), self.0, b.0)))
    }
    /// `if a > b { a } else { b }` per lane.
    #[inline(always)]
    pub fn max(self, b: Self) -> Self {
        Self(neon!(vbslq_f32(vcgtq_f32(self.0, b.0), self.0, b.0)))
    }
    /// `|x|`.
    #[inline(always)]
    pub fn abs(self) -> Self {
        Self(neon!(vabsq_f32(self.0)))
    }
    /// `a < b` per lane.
    #[inline(always)]
    pub fn cmplt(self, b: Self) -> M32x4 {
        M32x4(neon!(vcltq_f32(self.0, b.0)))
    }
    /// `a <= b` per lane.
    #[inline(always)]
    pub fn cmple(self, b: Self) -> M32x4 {
        M32x4(neon!(vcleq_f32(self.0, b.0)))
    }
    /// `a > b` per lane.
    #[inline(always)]
    pub fn cmpgt(self, b: Self) -> M32x4 {
        M32x4(neon!(vcgtq_f32(self.0, b.0)))
    }
    /// `a >= b` per lane.
    #[inline(always)]
    pub fn cmpge(self, b: Self) -> M32x4 {
        M32x4(neon!(vcgeq_f32(self.0, b.0)))
    }
    /// `a == b` per lane.
    #[inline(always)]
    pub fn cmpeq(self, b: Self) -> M32x4 {
        M32x4(neon!(vceqq_f32(self.0, b.0)))
    }
    /// `a != b` per lane (true with NaN).
    #[inline(always)]
    pub fn cmpne(self, b: Self) -> M32x4 {
        M32x4(neon!(vmvnq_u32(vceqq_f32(self.0, b.0))))
    }
    /// `|x| < inf` per lane.
    #[inline(always)]
    pub fn is_finite(self) -> M32x4 {
        self.abs().cmplt(Self::splat(f32::INFINITY))
    }
    /// Lanes whose sign bit is set.
    #[inline(always)]
    pub fn sign_mask(self) -> M32x4 {
        M32x4(neon!(vreinterpretq_u32_s32(vshrq_n_s32::<31>(
            vreinterpretq_s32_f32(self.0)
        ))))
    }
    /// Per lane: `a` where `m` is set, else `b`.
    #[inline(always)]
    pub fn select(m: M32x4, a: Self, b: Self) -> Self {
        Self(neon!(vbslq_f32(m.0, a.0, b.0)))
    }
    /// `min(min(l0, l1), min(l2, l3))`.
    #[inline(always)]
    pub fn hmin(self) -> f32 {
        super::scalar::F32x4::from_array(self.to_array()).hmin()
    }
    /// `max(max(l0, l1), max(l2, l3))`.
    #[inline(always)]
    pub fn hmax(self) -> f32 {
        super::scalar::F32x4::from_array(self.to_array()).hmax()
    }
    /// `v.x, v.y, v.z` in lanes 0–2, lane 3 zero.
    #[inline(always)]
    pub fn from_vec3a(v: glam::Vec3A) -> Self {
        Self::new(v.x, v.y, v.z, 0.0)
    }
    /// Each lane truncated toward zero to an i32; NaN lanes and lanes outside `(−2³¹, 2³¹)`
    /// give `i32::MIN` (the x86 rule; `fcvtzs` saturates instead, so those lanes are replaced).
    #[inline(always)]
    pub fn trunc_i32(self) -> [i32; 4] {
        let ok = self.abs().cmplt(Self::splat(2_147_483_648.0));
        let v = neon!(vbslq_s32(
            ok.0,
            vcvtq_s32_f32(self.0),
            vdupq_n_s32(i32::MIN)
        ));
        let mut out = [0i32; 4];
        // SAFETY: `out` is a valid, writable 16-byte buffer.
        unsafe { vst1q_s32(out.as_mut_ptr(), v) };
        out
    }
}

macro_rules! binop {
    ($tr:ident, $f:ident, $intr:ident) => {
        impl $tr for F32x4 {
            type Output = F32x4;
            #[inline(always)]
            fn $f(self, o: F32x4) -> F32x4 {
                F32x4(neon!($intr(self.0, o.0)))
            }
        }
    };
}
binop!(Add, add, vaddq_f32);
binop!(Sub, sub, vsubq_f32);
binop!(Mul, mul, vmulq_f32);
binop!(Div, div, vdivq_f32);

impl Neg for F32x4 {
    type Output = F32x4;
    #[inline(always)]
    fn neg(self) -> F32x4 {
        F32x4(neon!(vnegq_f32(self.0)))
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
        Self(neon!(vdupq_n_u32(if b { u32::MAX } else { 0 })))
    }
    /// Lanes from booleans.
    #[inline(always)]
    pub fn from_array(b: [bool; 4]) -> Self {
        let w = b.map(|x| if x { u32::MAX } else { 0 });
        // SAFETY: `w` is a valid [u32; 4].
        Self(unsafe { vld1q_u32(w.as_ptr()) })
    }
    /// Lanes from the low four bits of `bits` (bit `i` = lane `i`; the inverse of `bitmask`).
    #[inline(always)]
    pub fn from_bits(bits: u32) -> Self {
        Self::from_array([bits & 1 != 0, bits & 2 != 0, bits & 4 != 0, bits & 8 != 0])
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
    /// Bit `i` set when lane `i` is set.
    #[inline(always)]
    pub fn bitmask(self) -> u32 {
        let w = [1u32, 2, 4, 8];
        // SAFETY: `w` is a valid [u32; 4].
        let weights = unsafe { vld1q_u32(w.as_ptr()) };
        neon!(vaddvq_u32(vandq_u32(self.0, weights)))
    }
    /// True when some lane is set.
    #[inline(always)]
    pub fn any(self) -> bool {
        neon!(vmaxvq_u32(self.0)) != 0
    }
    /// True when every lane is set.
    #[inline(always)]
    pub fn all(self) -> bool {
        neon!(vminvq_u32(self.0)) != 0
    }
    /// True when no lane is set.
    #[inline(always)]
    pub fn none(self) -> bool {
        !self.any()
    }
    /// `self & !other`.
    #[inline(always)]
    pub fn andnot(self, other: Self) -> Self {
        Self(neon!(vbicq_u32(self.0, other.0)))
    }
}

macro_rules! maskop {
    ($tr:ident, $f:ident, $intr:ident) => {
        impl $tr for M32x4 {
            type Output = M32x4;
            #[inline(always)]
            fn $f(self, o: M32x4) -> M32x4 {
                M32x4(neon!($intr(self.0, o.0)))
            }
        }
    };
}
maskop!(BitAnd, bitand, vandq_u32);
maskop!(BitOr, bitor, vorrq_u32);
maskop!(BitXor, bitxor, veorq_u32);

impl Not for M32x4 {
    type Output = M32x4;
    #[inline(always)]
    fn not(self) -> M32x4 {
        M32x4(neon!(vmvnq_u32(self.0)))
    }
}
