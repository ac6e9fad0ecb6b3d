//! Portable scalar implementation of the 4-lane types: the reference ("scalar twin") for every
//! SIMD backend, and the implementation used under feature `force-scalar` or on targets without
//! SSE2/NEON. Every operation is defined here first; the SIMD backends must agree bit for bit.

use std::ops::{Add, BitAnd, BitOr, BitXor, Div, Mul, Neg, Not, Sub};

/// Four f32 lanes (scalar implementation).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(16))]
pub struct F32x4(pub(crate) [f32; 4]);

/// Four lane masks (scalar implementation).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct M32x4(pub(crate) [bool; 4]);

impl F32x4 {
    /// All lanes `x`.
    #[inline(always)]
    pub fn splat(x: f32) -> Self {
        Self([x; 4])
    }
    /// Lanes `a, b, c, d`.
    #[inline(always)]
    pub fn new(a: f32, b: f32, c: f32, d: f32) -> Self {
        Self([a, b, c, d])
    }
    /// Lanes from an array.
    #[inline(always)]
    pub fn from_array(a: [f32; 4]) -> Self {
        Self(a)
    }
    /// Lanes as an array.
    #[inline(always)]
    pub fn to_array(self) -> [f32; 4] {
        self.0
    }
    /// Lane `i` (`i < 4`).
    #[inline(always)]
    pub fn lane(self, i: usize) -> f32 {
        self.0[i]
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f32) -> f32) -> Self {
        Self([f(self.0[0]), f(self.0[1]), f(self.0[2]), f(self.0[3])])
    }
    #[inline(always)]
    fn zip(self, o: Self, f: impl Fn(f32, f32) -> f32) -> Self {
        Self([
            f(self.0[0], o.0[0]),
            f(self.0[1], o.0[1]),
            f(self.0[2], o.0[2]),
            f(self.0[3], o.0[3]),
        ])
    }
    #[inline(always)]
    fn cmp(self, o: Self, f: impl Fn(f32, f32) -> bool) -> M32x4 {
        M32x4([
            f(self.0[0], o.0[0]),
            f(self.0[1], o.0[1]),
            f(self.0[2], o.0[2]),
            f(self.0[3], o.0[3]),
        ])
    }
    /// `if a < b { a } else { b }` per lane (SSE `minps` semantics): when either lane is NaN,
    /// or both are zeros of either sign, the result is `b`.
    #[inline(always)]
    pub fn min(self, b: Self) -> Self {
        self.zip(b, |a, b| if a < b { a } else { b })
    }
    /// `if a > b { a } else { b }` per lane (SSE `maxps` semantics): when either lane is NaN,
    /// or both are zeros of either sign, the result is `b`.
    #[inline(always)]
    pub fn max(self, b: Self) -> Self {
        self.zip(b, |a, b| if a > b { a } else { b })
    }
    /// `|x|` (clears the sign bit, NaN stays NaN).
    #[inline(always)]
    pub fn abs(self) -> Self {
        self.map(|x| f32::from_bits(x.to_bits() & 0x7fff_ffff))
    }
    /// `a < b` per lane (false with NaN).
    #[inline(always)]
    pub fn cmplt(self, b: Self) -> M32x4 {
        self.cmp(b, |a, b| a < b)
    }
    /// `a <= b` per lane (false with NaN).
    #[inline(always)]
    pub fn cmple(self, b: Self) -> M32x4 {
        self.cmp(b, |a, b| a <= b)
    }
    /// `a > b` per lane (false with NaN).
    #[inline(always)]
    pub fn cmpgt(self, b: Self) -> M32x4 {
        self.cmp(b, |a, b| a > b)
    }
    /// `a >= b` per lane (false with NaN).
    #[inline(always)]
    pub fn cmpge(self, b: Self) -> M32x4 {
        self.cmp(b, |a, b| a >= b)
    }
    /// `a == b` per lane (false with NaN, `+0 == -0`).
    #[inline(always)]
    pub fn cmpeq(self, b: Self) -> M32x4 {
        self.cmp(b, |a, b| a == b)
    }
    /// `a != b` per lane (true with NaN).
    #[inline(always)]
    pub fn cmpne(self, b: Self) -> M32x4 {
        self.cmp(b, |a, b| a != b)
    }
    /// `|x| < inf` per lane: false for ±inf and NaN.
    #[inline(always)]
    pub fn is_finite(self) -> M32x4 {
        self.abs().cmplt(Self::splat(f32::INFINITY))
    }
    /// Lanes whose sign bit is set (`-0`, negative numbers, negative-signed NaN).
    #[inline(always)]
    pub fn sign_mask(self) -> M32x4 {
        M32x4(self.0.map(|x| x.is_sign_negative()))
    }
    /// Per lane: `a` where `m` is set, else `b`.
    #[inline(always)]
    pub fn select(m: M32x4, a: Self, b: Self) -> Self {
        Self([
            if m.0[0] { a.0[0] } else { b.0[0] },
            if m.0[1] { a.0[1] } else { b.0[1] },
            if m.0[2] { a.0[2] } else { b.0[2] },
            if m.0[3] { a.0[3] } else { b.0[3] },
        ])
    }
    /// `min(min(l0, l1), min(l2, l3))` with the lane [`min`](Self::min) semantics.
    #[inline(always)]
    pub fn hmin(self) -> f32 {
        let [a, b, c, d] = self.0;
        let m = |a: f32, b: f32| if a < b { a } else { b };
        m(m(a, b), m(c, d))
    }
    /// `max(max(l0, l1), max(l2, l3))` with the lane [`max`](Self::max) semantics.
    #[inline(always)]
    pub fn hmax(self) -> f32 {
        let [a, b, c, d] = self.0;
        let m = |a: f32, b: f32| if a > b { a } else { b };
        m(m(a, b), m(c, d))
    }
    /// `v.x, v.y, v.z` in lanes 0–2, lane 3 zero.
    #[inline(always)]
    pub fn from_vec3a(v: glam::Vec3A) -> Self {
        Self([v.x, v.y, v.z, 0.0])
    }
    /// Each lane truncated toward zero to an i32; NaN lanes and lanes outside `(−2³¹, 2³¹)`
    /// give `i32::MIN` (the x86 `cvttps2dq` rule).
    #[inline(always)]
    pub fn trunc_i32(self) -> [i32; 4] {
        self.0.map(|x| {
            if x.abs() < 2_147_483_648.0 {
                x as i32
            } else {
                i32::MIN
            }
        })
    }
}

macro_rules! binop {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for F32x4 {
            type Output = F32x4;
            #[inline(always)]
            fn $f(self, o: F32x4) -> F32x4 {
                self.zip(o, |a, b| a $op b)
            }
        }
    };
}
binop!(Add, add, +);
binop!(Sub, sub, -);
binop!(Mul, mul, *);
binop!(Div, div, /);

impl Neg for F32x4 {
    type Output = F32x4;
    /// Flips the sign bit (`-(+0) = -0`, NaN stays NaN).
    #[inline(always)]
    fn neg(self) -> F32x4 {
        self.map(|x| f32::from_bits(x.to_bits() ^ 0x8000_0000))
    }
}

impl M32x4 {
    /// All lanes `b`.
    #[inline(always)]
    pub fn splat(b: bool) -> Self {
        Self([b; 4])
    }
    /// Lanes from booleans.
    #[inline(always)]
    pub fn from_array(b: [bool; 4]) -> Self {
        Self(b)
    }
    /// Lanes from the low four bits of `bits` (bit `i` = lane `i`; the inverse of `bitmask`).
    #[inline(always)]
    pub fn from_bits(bits: u32) -> Self {
        Self::from_array([bits & 1 != 0, bits & 2 != 0, bits & 4 != 0, bits & 8 != 0])
    }
    /// Lanes as booleans.
    #[inline(always)]
    pub fn to_array(self) -> [bool; 4] {
        self.0
    }
    /// Lane `i` (`i < 4`).
    #[inline(always)]
    pub fn lane(self, i: usize) -> bool {
        self.0[i]
    }
    /// Bit `i` set when lane `i` is set (like `movmskps`).
    #[inline(always)]
    pub fn bitmask(self) -> u32 {
        self.0[0] as u32
            | (self.0[1] as u32) << 1
            | (self.0[2] as u32) << 2
            | (self.0[3] as u32) << 3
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
        Self([
            self.0[0] && !other.0[0],
            self.0[1] && !other.0[1],
            self.0[2] && !other.0[2],
            self.0[3] && !other.0[3],
        ])
    }
}

macro_rules! maskop {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for M32x4 {
            type Output = M32x4;
            #[inline(always)]
            fn $f(self, o: M32x4) -> M32x4 {
                M32x4([
                    self.0[0] $op o.0[0],
                    self.0[1] $op o.0[1],
                    self.0[2] $op o.0[2],
                    self.0[3] $op o.0[3],
                ])
            }
        }
    };
}
maskop!(BitAnd, bitand, &);
maskop!(BitOr, bitor, |);
maskop!(BitXor, bitxor, ^);

impl Not for M32x4 {
    type Output = M32x4;
    #[inline(always)]
    fn not(self) -> M32x4 {
        M32x4(self.0.map(|b| !b))
    }
}
