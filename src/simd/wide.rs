//! Wide packets (`N` = 4, 8, 16, … lanes) with the slab and watertight tests of [`super::ray4`]
//! on the widest ISA the CPU has: AVX-512F (16 lanes per register), AVX2 (8), else the 4-lane
//! [`F32x4`] path. The ISA is detected once with `is_x86_feature_detected!` and cached; a CPU
//! without AVX2/AVX-512 (or a non-x86_64 build, or feature `force-scalar`) runs the 4-lane path.
//!
//! Formulas: Tavian Barnes 2022 inclusive slab test with exit scale `1 + 2γ(3)` (see
//! [`super::slab4`]) and Woop, Benthin, Wald 2013 watertight test (see
//! [`super::intersect_tri4`]); every width gives the same bits as the scalar kernels
//! ([`Aabb::intersect_ray`], [`intersect_f32`](crate::geom::watertight::intersect_f32)), because
//! `vminps`/`vmaxps` on AVX/AVX-512 have the SSE NaN semantics, compares are ordered and quiet,
//! and no FMA is used.

use super::shear::ShearN;
use super::{intersect_tri4, slab4, F32x4, Ray4, RayPre4};
use crate::geom::watertight::{edge_functions_f64, RayPre};
use crate::math::{Aabb, Ray};
use glam::Vec3A;
use std::sync::atomic::{AtomicU8, Ordering};

/// The instruction set a wide kernel runs on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
#[non_exhaustive]
pub enum Isa {
    /// 4-lane [`F32x4`] (SSE2 / NEON / scalar).
    Lane4,
    /// AVX2, 8 lanes per register.
    Avx2,
    /// AVX-512F, 16 lanes per register.
    Avx512,
}

static DETECTED: AtomicU8 = AtomicU8::new(0);

impl Isa {
    /// The widest ISA of this CPU (detected once, then cached).
    pub fn detect() -> Isa {
        match DETECTED.load(Ordering::Relaxed) {
            1 => return Isa::Lane4,
            2 => return Isa::Avx2,
            3 => return Isa::Avx512,
            _ => {}
        }
        let isa = detect_uncached();
        DETECTED.store(isa as u8 + 1, Ordering::Relaxed);
        isa
    }

    /// True when this CPU can run `self`.
    pub fn is_available(self) -> bool {
        self <= Isa::detect()
    }

    /// Every ISA this CPU can run, narrowest first.
    pub fn available() -> Vec<Isa> {
        [Isa::Lane4, Isa::Avx2, Isa::Avx512]
            .into_iter()
            .filter(|i| i.is_available())
            .collect()
    }

    /// A short name: `lane4`, `avx2`, `avx512`.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Lane4 => "lane4",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }
}

#[cfg(all(target_arch = "x86_64", not(feature = "force-scalar")))]
fn detect_uncached() -> Isa {
    if is_x86_feature_detected!("avx512f") {
        Isa::Avx512
    } else if is_x86_feature_detected!("avx2") {
        Isa::Avx2
    } else {
        Isa::Lane4
    }
}

#[cfg(not(all(target_arch = "x86_64", not(feature = "force-scalar"))))]
fn detect_uncached() -> Isa {
    Isa::Lane4
}

/// `N` rays in structure-of-arrays layout (`N` a multiple of 4, at most 32). Like [`Ray4`], with
/// the active lanes as a bit mask (bit `i` = lane `i`).
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub struct RayN<const N: usize> {
    /// Origins, one array per axis.
    pub o: [[f32; N]; 3],
    /// Directions, one array per axis.
    pub d: [[f32; N]; 3],
    /// Reciprocal directions, one array per axis.
    pub inv_d: [[f32; N]; 3],
    /// Near ends of the ranges.
    pub t_min: [f32; N],
    /// Far ends of the ranges.
    pub t_max: [f32; N],
    /// Bit `i`: lane `i` holds a ray.
    pub active: u32,
}

/// Eight rays.
pub type Ray8 = RayN<8>;
/// Sixteen rays.
pub type Ray16 = RayN<16>;

impl<const N: usize> RayN<N> {
    const LANES_OK: () = assert!(
        N > 0 && N.is_multiple_of(4) && N <= 32,
        "RayN: N must be 4, 8, …, 32"
    );

    /// Origin and direction of lane `i` (`i < N`).
    #[inline]
    pub(crate) fn lane_ray(&self, i: usize) -> (Vec3A, Vec3A) {
        let at = |a: &[[f32; N]; 3]| Vec3A::new(a[0][i], a[1][i], a[2][i]);
        (at(&self.o), at(&self.d))
    }

    /// Packs up to `N` rays; missing and invalid rays are inactive lanes.
    pub fn from_rays(rays: &[Ray]) -> Self {
        let () = Self::LANES_OK;
        let mut r = Self {
            o: [[0.0; N]; 3],
            d: [[0.0; N]; 3],
            inv_d: [[0.0; N]; 3],
            t_min: [0.0; N],
            t_max: [-1.0; N],
            active: 0,
        };
        for (i, ray) in rays.iter().take(N).enumerate() {
            let inv = ray.inv_dir();
            for a in 0..3 {
                r.o[a][i] = ray.origin[a];
                r.d[a][i] = ray.dir[a];
                r.inv_d[a][i] = inv[a];
            }
            r.t_min[i] = ray.t_min;
            r.t_max[i] = ray.t_max;
            r.active |= (ray.is_valid() as u32) << i;
        }
        r
    }

    /// Lane `i` as a single ray.
    pub fn lane(&self, i: usize) -> Ray {
        Ray {
            origin: Vec3A::new(self.o[0][i], self.o[1][i], self.o[2][i]),
            dir: Vec3A::new(self.d[0][i], self.d[1][i], self.d[2][i]),
            t_min: self.t_min[i],
            t_max: self.t_max[i],
        }
    }

    /// Lanes `4c .. 4c+4` as a [`Ray4`].
    pub fn chunk4(&self, c: usize) -> Ray4 {
        let s = 4 * c;
        let q = |x: &[f32; N]| [x[s], x[s + 1], x[s + 2], x[s + 3]];
        Ray4 {
            o: [q(&self.o[0]), q(&self.o[1]), q(&self.o[2])],
            d: [q(&self.d[0]), q(&self.d[1]), q(&self.d[2])],
            inv_d: [q(&self.inv_d[0]), q(&self.inv_d[1]), q(&self.inv_d[2])],
            t_min: q(&self.t_min),
            t_max: q(&self.t_max),
            active: [0, 1, 2, 3].map(|i| self.active >> (s + i) & 1 != 0),
        }
    }
}

/// Output of a wide slab or triangle test: hit bit mask and per-lane values.
#[derive(Clone, Copy, Debug)]
pub struct SlabN<const N: usize> {
    /// Bit `i`: lane `i` meets the box within its range.
    pub hit: u32,
    /// Entry distances.
    pub t_near: [f32; N],
    /// Exit distances.
    pub t_far: [f32; N],
}

/// Slab test of `N` rays against `b` with per-lane upper bounds `t_max`, on the widest
/// available ISA (see [`slab_n_isa`]).
#[inline]
pub fn slab_n<const N: usize>(rays: &RayN<N>, b: &Aabb, t_max: &[f32; N]) -> SlabN<N> {
    slab_n_isa(Isa::detect(), rays, b, t_max)
}

/// Slab test of `N` rays on `isa` (or the next narrower ISA when `isa` is unavailable or `N` is
/// not a multiple of its width). Per lane equal to [`slab4`] / [`Aabb::intersect_ray`]: same hit
/// bits, and `t_near`/`t_far` equal as values in hit lanes.
#[inline]
pub fn slab_n_isa<const N: usize>(
    isa: Isa,
    rays: &RayN<N>,
    b: &Aabb,
    t_max: &[f32; N],
) -> SlabN<N> {
    let mut out = SlabN {
        hit: 0,
        t_near: [0.0; N],
        t_far: [0.0; N],
    };
    let isa = if isa.is_available() {
        isa
    } else {
        Isa::detect()
    };
    #[cfg(all(target_arch = "x86_64", not(feature = "force-scalar")))]
    {
        if isa == Isa::Avx512 && N.is_multiple_of(16) {
            // SAFETY: AVX-512F was detected at run time (`is_available`).
            out.hit = unsafe { x86::avx512::slab(rays, b, t_max, &mut out.t_near, &mut out.t_far) };
            return out;
        }
        if isa >= Isa::Avx2 && N.is_multiple_of(8) && is_avx2() {
            // SAFETY: AVX2 was detected at run time (`is_avx2`).
            out.hit = unsafe { x86::avx2::slab(rays, b, t_max, &mut out.t_near, &mut out.t_far) };
            return out;
        }
    }
    let _ = isa;
    for c in 0..N / 4 {
        let r4 = rays.chunk4(c);
        let tm = F32x4::new(
            t_max[4 * c],
            t_max[4 * c + 1],
            t_max[4 * c + 2],
            t_max[4 * c + 3],
        );
        let (h, t0, t1) = slab4(&r4, b, tm);
        out.hit |= h.bitmask() << (4 * c);
        out.t_near[4 * c..4 * c + 4].copy_from_slice(&t0.to_array());
        out.t_far[4 * c..4 * c + 4].copy_from_slice(&t1.to_array());
    }
    out
}

#[cfg(all(target_arch = "x86_64", not(feature = "force-scalar")))]
fn is_avx2() -> bool {
    static AVX2: AtomicU8 = AtomicU8::new(0);
    match AVX2.load(Ordering::Relaxed) {
        1 => false,
        2 => true,
        _ => {
            let y = is_x86_feature_detected!("avx2");
            AVX2.store(1 + y as u8, Ordering::Relaxed);
            y
        }
    }
}

/// Per-packet precomputation of the watertight test for `N` lanes (each lane exactly
/// [`RayPre::new`]).
///
/// **Mixed dominant axes**: the wide kernels need one axis permutation for the packet; when the
/// active lanes disagree, the packet is run as 4-lane chunks through [`intersect_tri4`], whose
/// per-lane permutation handles it. The bits are the same either way.
#[derive(Clone, Copy, Debug)]
#[cfg_attr(
    not(all(target_arch = "x86_64", not(feature = "force-scalar"))),
    allow(dead_code)
)]
pub struct RayPreN<const N: usize> {
    /// Origin components already permuted to (kx, ky, kz) when `perm` is `Some`, in world
    /// order otherwise.
    org: [[f32; N]; 3],
    /// Shear constants and each lane's axes.
    shear: ShearN<N>,
    t_min: [f32; N],
    active: u32,
    perm: Option<[usize; 3]>,
}

impl<const N: usize> RayPreN<N> {
    /// Precomputes the lanes of `rays`, four lanes at a time (`ShearN`).
    pub fn new(rays: &RayN<N>) -> Self {
        let shear = ShearN::new(&rays.d);
        let perm = shear.uniform_axes(rays.active);
        let k = perm.unwrap_or([0, 1, 2]);
        Self {
            org: k.map(|a| rays.o[a]),
            shear,
            t_min: rays.t_min,
            active: rays.active,
            perm,
        }
    }

    /// True when all active lanes share one axis permutation (wide kernels apply).
    pub fn is_uniform(&self) -> bool {
        self.perm.is_some()
    }

    /// The scalar precomputation of lane `i` (`t_max = +inf`).
    fn lane(&self, i: usize) -> RayPre {
        let k = self.perm.unwrap_or([0, 1, 2]);
        let mut org = [0.0f32; 3];
        for j in 0..3 {
            org[k[j]] = self.org[j][i];
        }
        let [kx, ky, kz] = self.shear.axes(i);
        RayPre {
            org: Vec3A::from_array(org),
            kx,
            ky,
            kz,
            sx: self.shear.sx[i],
            sy: self.shear.sy[i],
            sz: self.shear.sz[i],
            t_min: self.t_min[i],
            t_max: f32::INFINITY,
        }
    }
}

/// Output of [`intersect_tri_n`]: hit bit mask, `t` and barycentrics `u, v` per lane
/// (unspecified in lanes that miss).
#[derive(Clone, Copy, Debug)]
pub struct TriN<const N: usize> {
    /// Bit `i`: lane `i` hits the triangle.
    pub hit: u32,
    /// Distances.
    pub t: [f32; N],
    /// Barycentric weights of vertex 1.
    pub u: [f32; N],
    /// Barycentric weights of vertex 2.
    pub v: [f32; N],
}

/// Watertight test of `N` rays against one triangle on the widest available ISA.
#[inline]
pub fn intersect_tri_n<const N: usize>(
    p: &RayPreN<N>,
    v0: Vec3A,
    v1: Vec3A,
    v2: Vec3A,
    t_max: &[f32; N],
) -> TriN<N> {
    intersect_tri_n_isa(Isa::detect(), p, v0, v1, v2, t_max)
}

/// Watertight test of `N` rays against one triangle on `isa` (or narrower, as for
/// [`slab_n_isa`]). Per lane bit for bit equal to
/// [`intersect_f32`](crate::geom::watertight::intersect_f32) with that lane's `t_max`.
#[inline]
pub fn intersect_tri_n_isa<const N: usize>(
    isa: Isa,
    p: &RayPreN<N>,
    v0: Vec3A,
    v1: Vec3A,
    v2: Vec3A,
    t_max: &[f32; N],
) -> TriN<N> {
    let mut out = TriN {
        hit: 0,
        t: [0.0; N],
        u: [0.0; N],
        v: [0.0; N],
    };
    let isa = if isa.is_available() {
        isa
    } else {
        Isa::detect()
    };
    #[cfg(all(target_arch = "x86_64", not(feature = "force-scalar")))]
    if let Some(k) = p.perm {
        let vk = |v: Vec3A| [v[k[0]], v[k[1]], v[k[2]]];
        let (a, b, c) = (vk(v0), vk(v1), vk(v2));
        if isa == Isa::Avx512 && N.is_multiple_of(16) {
            // SAFETY: AVX-512F was detected at run time (`is_available`).
            out.hit =
                unsafe { x86::avx512::tri(p, a, b, c, t_max, &mut out.t, &mut out.u, &mut out.v) };
            return out;
        }
        if isa >= Isa::Avx2 && N.is_multiple_of(8) && is_avx2() {
            // SAFETY: AVX2 was detected at run time (`is_avx2`).
            out.hit =
                unsafe { x86::avx2::tri(p, a, b, c, t_max, &mut out.t, &mut out.u, &mut out.v) };
            return out;
        }
    }
    let _ = isa;
    for c in 0..N / 4 {
        let s = 4 * c;
        let pre = RayPre4::from_lanes(
            [p.lane(s), p.lane(s + 1), p.lane(s + 2), p.lane(s + 3)],
            [0, 1, 2, 3].map(|i| p.active >> (s + i) & 1 != 0),
        );
        let tm = F32x4::new(t_max[s], t_max[s + 1], t_max[s + 2], t_max[s + 3]);
        let (h, t, u, v) = intersect_tri4(&pre, v0, v1, v2, tm);
        out.hit |= h.bitmask() << s;
        out.t[s..s + 4].copy_from_slice(&t.to_array());
        out.u[s..s + 4].copy_from_slice(&u.to_array());
        out.v[s..s + 4].copy_from_slice(&v.to_array());
    }
    out
}

/// The f64 recomputation of the edge functions for the `lanes` of one register chunk, shared by
/// the wide kernels (`e` = ax, ay, bx, by, cx, cy).
#[cfg_attr(
    not(all(target_arch = "x86_64", not(feature = "force-scalar"))),
    allow(dead_code)
)]
#[cold]
#[inline(never)]
fn fix_lanes(
    lanes: u32,
    e: &[[f32; 16]; 6],
    u: &mut [f32; 16],
    v: &mut [f32; 16],
    w: &mut [f32; 16],
) {
    for i in 0..16 {
        if lanes >> i & 1 != 0 {
            (u[i], v[i], w[i]) =
                edge_functions_f64(e[0][i], e[1][i], e[2][i], e[3][i], e[4][i], e[5][i]);
        }
    }
}

#[cfg(all(target_arch = "x86_64", not(feature = "force-scalar")))]
pub(super) mod x86 {
    //! The AVX2 and AVX-512F kernels. One body (`kernels!`) is instantiated per ISA over a
    //! small set of `#[target_feature]` helpers with the same names, so both widths run the
    //! identical operation sequence.
    #![allow(unused_unsafe)]

    macro_rules! kernels {
        ($feat:literal) => {
            use super::super::{RayN, RayPreN};
            use crate::math::{Aabb, SLAB_EXIT_SCALE};

            /// Slab test of all lanes, `W` at a time (`N % W == 0`). Returns the hit bits.
            #[target_feature(enable = $feat)]
            pub(in crate::simd) unsafe fn slab<const N: usize>(
                r: &RayN<N>,
                b: &Aabb,
                t_max: &[f32; N],
                t_near: &mut [f32; N],
                t_far: &mut [f32; N],
            ) -> u32 {
                let g = splat(SLAB_EXIT_SCALE);
                let mut bits = 0u32;
                let mut c = 0;
                while c + W <= N {
                    let mut t0 = ld(&r.t_min[c..c + W]);
                    let mut t1 = ld(&t_max[c..c + W]);
                    for a in 0..3 {
                        let o = ld(&r.o[a][c..c + W]);
                        let inv = ld(&r.inv_d[a][c..c + W]);
                        let ta = mul(sub(splat(b.min[a]), o), inv);
                        let tb = mul(sub(splat(b.max[a]), o), inv);
                        t0 = min(max(ta, t0), max(tb, t0));
                        t1 = max(min(mul(ta, g), t1), min(mul(tb, g), t1));
                    }
                    st(t0, &mut t_near[c..c + W]);
                    st(t1, &mut t_far[c..c + W]);
                    bits |= le(t0, t1) << c;
                    c += W;
                }
                bits & r.active
            }

            /// Watertight test of all lanes, `W` at a time, for a packet with one axis
            /// permutation; `a, b, c` are the vertices already permuted to (kx, ky, kz).
            #[allow(clippy::too_many_arguments)]
            #[target_feature(enable = $feat)]
            pub(in crate::simd) unsafe fn tri<const N: usize>(
                p: &RayPreN<N>,
                va: [f32; 3],
                vb: [f32; 3],
                vc: [f32; 3],
                t_max: &[f32; N],
                t_out: &mut [f32; N],
                u_out: &mut [f32; N],
                v_out: &mut [f32; N],
            ) -> u32 {
                let mut bits = 0u32;
                let mut c = 0;
                while c + W <= N {
                    let o = [
                        ld(&p.org[0][c..c + W]),
                        ld(&p.org[1][c..c + W]),
                        ld(&p.org[2][c..c + W]),
                    ];
                    // A macro, not a closure: closures would not inherit the target feature.
                    macro_rules! rel {
                        ($v:expr) => {
                            [
                                sub(splat($v[0]), o[0]),
                                sub(splat($v[1]), o[1]),
                                sub(splat($v[2]), o[2]),
                            ]
                        };
                    }
                    let shear = [
                        ld(&p.shear.sx[c..c + W]),
                        ld(&p.shear.sy[c..c + W]),
                        ld(&p.shear.sz[c..c + W]),
                    ];
                    let (ok, t, bu, bv) = tri_core(
                        [rel!(va), rel!(vb), rel!(vc)],
                        shear,
                        ld(&p.t_min[c..c + W]),
                        ld(&t_max[c..c + W]),
                        (p.active >> c) & LANE_BITS,
                    );
                    if ok != 0 {
                        st(t, &mut t_out[c..c + W]);
                        st(bu, &mut u_out[c..c + W]);
                        st(bv, &mut v_out[c..c + W]);
                        bits |= ok << c;
                    }
                    c += W;
                }
                bits
            }

            /// The watertight test on `W` lanes ([`intersect_f32`]'s operations in its order):
            /// `rel` are the vertices relative to each lane's origin, permuted to (kx, ky, kz),
            /// `shear` = (sx, sy, sz). Returns the hit bits among `active` and `t, u, v`
            /// (unspecified when no bit is set).
            ///
            /// [`intersect_f32`]: crate::geom::watertight::intersect_f32
            #[inline]
            #[target_feature(enable = $feat)]
            pub(in crate::simd) fn tri_core(
                rel: [[V; 3]; 3],
                [sx, sy, sz]: [V; 3],
                t_min: V,
                t_max: V,
                active: u32,
            ) -> (u32, V, V, V) {
                let zero = splat(0.0);
                let inf = splat(f32::INFINITY);
                let [[a_x, a_y, a_z], [b_x, b_y, b_z], [c_x, c_y, c_z]] = rel;
                let ax = sub(a_x, mul(sx, a_z));
                let ay = sub(a_y, mul(sy, a_z));
                let bx = sub(b_x, mul(sx, b_z));
                let by = sub(b_y, mul(sy, b_z));
                let cx = sub(c_x, mul(sx, c_z));
                let cy = sub(c_y, mul(sy, c_z));
                let mut u = sub(mul(cx, by), mul(cy, bx));
                let mut v = sub(mul(ax, cy), mul(ay, cx));
                let mut w = sub(mul(bx, ay), mul(by, ax));
                let fb = (eq(u, zero) | eq(v, zero) | eq(w, zero)) & active;
                if fb != 0 {
                    let mut e = [[0.0f32; 16]; 6];
                    for (dst, src) in e.iter_mut().zip([ax, ay, bx, by, cx, cy]) {
                        st(src, &mut dst[..W]);
                    }
                    let (mut uu, mut vv, mut ww) = ([0.0f32; 16], [0.0f32; 16], [0.0f32; 16]);
                    st(u, &mut uu[..W]);
                    st(v, &mut vv[..W]);
                    st(w, &mut ww[..W]);
                    super::super::fix_lanes(fb, &e, &mut uu, &mut vv, &mut ww);
                    u = ld(&uu[..W]);
                    v = ld(&vv[..W]);
                    w = ld(&ww[..W]);
                }
                let neg = lt(u, zero) | lt(v, zero) | lt(w, zero);
                let pos = gt(u, zero) | gt(v, zero) | gt(w, zero);
                let det = add(add(u, v), w);
                let inside = active & !(neg & pos) & !eq(det, zero);
                if inside & LANE_BITS == 0 {
                    // Most (packet, triangle) pairs end here, before the division.
                    return (0, zero, zero, zero);
                }
                let t_scaled = add(
                    add(mul(u, mul(sz, a_z)), mul(v, mul(sz, b_z))),
                    mul(w, mul(sz, c_z)),
                );
                let rcp = div(splat(1.0), det);
                let t = mul(t_scaled, rcp);
                let bu = mul(v, rcp);
                let bv = mul(w, rcp);
                let ok = inside
                    & ge(t, t_min)
                    & le(t, t_max)
                    & lt(abs(t), inf)
                    & lt(abs(add(bu, bv)), inf);
                (ok & LANE_BITS, t, bu, bv)
            }
        };
    }

    pub(in crate::simd) mod avx2 {
        use std::arch::x86_64::*;
        pub(in crate::simd) type V = __m256;
        pub(in crate::simd) const W: usize = 8;
        pub(in crate::simd) const LANE_BITS: u32 = 0xff;

        // Helpers: `#[target_feature]` functions inline into the kernels (same features).
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(in crate::simd) fn ld(s: &[f32]) -> V {
            assert!(s.len() >= W);
            // SAFETY: `s` holds at least W floats (checked above); unaligned load.
            unsafe { _mm256_loadu_ps(s.as_ptr()) }
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(in crate::simd) fn st(v: V, s: &mut [f32]) {
            assert!(s.len() >= W);
            // SAFETY: `s` has room for W floats (checked above); unaligned store.
            unsafe { _mm256_storeu_ps(s.as_mut_ptr(), v) }
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(in crate::simd) fn splat(x: f32) -> V {
            _mm256_set1_ps(x)
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(in crate::simd) fn add(a: V, b: V) -> V {
            _mm256_add_ps(a, b)
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(in crate::simd) fn sub(a: V, b: V) -> V {
            _mm256_sub_ps(a, b)
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(in crate::simd) fn mul(a: V, b: V) -> V {
            _mm256_mul_ps(a, b)
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(in crate::simd) fn div(a: V, b: V) -> V {
            _mm256_div_ps(a, b)
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(in crate::simd) fn min(a: V, b: V) -> V {
            _mm256_min_ps(a, b)
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(in crate::simd) fn max(a: V, b: V) -> V {
            _mm256_max_ps(a, b)
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(in crate::simd) fn abs(a: V) -> V {
            _mm256_and_ps(a, _mm256_castsi256_ps(_mm256_set1_epi32(0x7fff_ffff)))
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(in crate::simd) fn le(a: V, b: V) -> u32 {
            _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(a, b)) as u32
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(in crate::simd) fn lt(a: V, b: V) -> u32 {
            _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LT_OQ>(a, b)) as u32
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(in crate::simd) fn gt(a: V, b: V) -> u32 {
            _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_GT_OQ>(a, b)) as u32
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(in crate::simd) fn ge(a: V, b: V) -> u32 {
            _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_GE_OQ>(a, b)) as u32
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(in crate::simd) fn eq(a: V, b: V) -> u32 {
            _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_EQ_OQ>(a, b)) as u32
        }

        kernels!("avx2");
    }

    // The AVX-512F intrinsics are stable since Rust 1.89, hence the crate's `rust-version`.
    pub(in crate::simd) mod avx512 {
        use std::arch::x86_64::*;
        pub(in crate::simd) type V = __m512;
        pub(in crate::simd) const W: usize = 16;
        pub(in crate::simd) const LANE_BITS: u32 = 0xffff;

        #[inline]
        #[target_feature(enable = "avx512f")]
        pub(in crate::simd) fn ld(s: &[f32]) -> V {
            assert!(s.len() >= W);
            // SAFETY: `s` holds at least W floats (checked above); unaligned load.
            unsafe { _mm512_loadu_ps(s.as_ptr()) }
        }
        #[inline]
        #[target_feature(enable = "avx512f")]
        pub(in crate::simd) fn st(v: V, s: &mut [f32]) {
            assert!(s.len() >= W);
            // SAFETY: `s` has room for W floats (checked above); unaligned store.
            unsafe { _mm512_storeu_ps(s.as_mut_ptr(), v) }
        }
        #[inline]
        #[target_feature(enable = "avx512f")]
        pub(in crate::simd) fn splat(x: f32) -> V {
            _mm512_set1_ps(x)
        }
        #[inline]
        #[target_feature(enable = "avx512f")]
        pub(in crate::simd) fn add(a: V, b: V) -> V {
            _mm512_add_ps(a, b)
        }
        #[inline]
        #[target_feature(enable = "avx512f")]
        pub(in crate::simd) fn sub(a: V, b: V) -> V {
            _mm512_sub_ps(a, b)
        }
        #[inline]
        #[target_feature(enable = "avx512f")]
        pub(in crate::simd) fn mul(a: V, b: V) -> V {
            _mm512_mul_ps(a, b)
        }
        #[inline]
        #[target_feature(enable = "avx512f")]
        pub(in crate::simd) fn div(a: V, b: V) -> V {
            _mm512_div_ps(a, b)
        }
        #[inline]
        #[target_feature(enable = "avx512f")]
        pub(in crate::simd) fn min(a: V, b: V) -> V {
            _mm512_min_ps(a, b)
        }
        #[inline]
        #[target_feature(enable = "avx512f")]
        pub(in crate::simd) fn max(a: V, b: V) -> V {
            _mm512_max_ps(a, b)
        }
        #[inline]
        #[target_feature(enable = "avx512f")]
        pub(in crate::simd) fn abs(a: V) -> V {
            _mm512_abs_ps(a)
        }
        #[inline]
        #[target_feature(enable = "avx512f")]
        pub(in crate::simd) fn le(a: V, b: V) -> u32 {
            _mm512_cmp_ps_mask::<_CMP_LE_OQ>(a, b) as u32
        }
        #[inline]
        #[target_feature(enable = "avx512f")]
        pub(in crate::simd) fn lt(a: V, b: V) -> u32 {
            _mm512_cmp_ps_mask::<_CMP_LT_OQ>(a, b) as u32
        }
        #[inline]
        #[target_feature(enable = "avx512f")]
        pub(in crate::simd) fn gt(a: V, b: V) -> u32 {
            _mm512_cmp_ps_mask::<_CMP_GT_OQ>(a, b) as u32
        }
        #[inline]
        #[target_feature(enable = "avx512f")]
        pub(in crate::simd) fn ge(a: V, b: V) -> u32 {
            _mm512_cmp_ps_mask::<_CMP_GE_OQ>(a, b) as u32
        }
        #[inline]
        #[target_feature(enable = "avx512f")]
        pub(in crate::simd) fn eq(a: V, b: V) -> u32 {
            _mm512_cmp_ps_mask::<_CMP_EQ_OQ>(a, b) as u32
        }

        kernels!("avx512f");
    }
}
