//! Wide packet traversal of the kd-tree: `N` rays (16 = a 4×4 pixel block on AVX-512) with
//! one shared stack and per-packet decisions (Wald's thesis, "OR" packet traversal; docs/algorithms.md
//! §3.2), the node step in 4-lane SIMD chunks and the leaf test through the wide watertight
//! kernel [`intersect_tri_n`] (one call tests all `N` rays against one triangle).
//!
//! Per inner node and lane the interval `[t0, t1]` is cut at `t_split = (split − o_a)·(1/d_a)`,
//! widened by its rounding bound exactly as the single-ray path does ([`split_band`]); the packet
//! visits the near child when some lane has `t0 <= hi`, the far child when some lane has
//! `t1 >= lo`. A lane that does not need a child simply carries an empty interval there
//! (`t0 > t1`), so lane state lives in the intervals and no mask is kept: a cell popped from the
//! stack is clipped to `[t0, min(t1, best_t)]` per lane, which also retires lanes whose closest
//! hit lies before the cell. Hits are kept with the tie rule of [`Hit::closer_than`].
//!
//! [`split_band`]: super::traverse::split_band

use super::node::KdTree;
use super::traverse::STACK;
use crate::accel::Counters;
use crate::math::{gamma, Hit};
use crate::scene::hit_filter::keep_lanes;
use crate::scene::Frame;
use crate::simd::{intersect_tri_n, F32x4, RayN, RayPreN};

const SPLIT_PAD: f32 = 2.0 * gamma(3);

#[inline(always)]
fn ld<const N: usize>(a: &[f32; N], c: usize) -> F32x4 {
    F32x4::new(a[4 * c], a[4 * c + 1], a[4 * c + 2], a[4 * c + 3])
}

#[inline(always)]
fn st<const N: usize>(a: &mut [f32; N], c: usize, v: F32x4) {
    a[4 * c..4 * c + 4].copy_from_slice(&v.to_array());
}

/// The closest hits found so far for the lanes of a packet (`tri == u32::MAX`: none).
#[derive(Clone, Copy, Debug)]
pub(super) struct PacketHits<const N: usize> {
    pub t: [f32; N],
    pub tri: [u32; N],
    pub u: [f32; N],
    pub v: [f32; N],
}

impl<const N: usize> PacketHits<N> {
    /// No hits yet; `t` starts at each lane's `t_max`.
    pub(crate) fn new(rays: &RayN<N>) -> Self {
        Self {
            t: rays.t_max,
            tri: [u32::MAX; N],
            u: [0.0; N],
            v: [0.0; N],
        }
    }

    /// Lane `i`'s hit (mesh id filled in from `frame`).
    #[inline]
    pub(crate) fn hit(&self, frame: &Frame, i: usize) -> Option<Hit> {
        (self.tri[i] != u32::MAX).then(|| Hit {
            t: self.t[i],
            tri: self.tri[i],
            mesh: frame.mesh_of(self.tri[i]),
            u: self.u[i],
            v: self.v[i],
        })
    }
}

/// Bit `i` set when lane `i`'s direction octant (sign bits of `1/d`) is `o`; one mask per
/// distinct octant among the lanes of `mask`, in order of first lane.
pub(super) fn octant_masks<const N: usize>(
    rays: &RayN<N>,
    mask: u32,
) -> ([u32; 8], [u8; 8], usize) {
    let mut masks = [0u32; 8];
    let mut octs = [0u8; 8];
    let mut k = 0;
    let mut m = mask;
    while m != 0 {
        let i = m.trailing_zeros() as usize;
        m &= m - 1;
        let o = (0..3)
            .map(|a| (rays.inv_d[a][i].is_sign_negative() as u8) << a)
            .sum::<u8>();
        match octs[..k].iter().position(|&x| x == o) {
            Some(j) => masks[j] |= 1 << i,
            None => {
                octs[k] = o;
                masks[k] = 1 << i;
                k += 1;
            }
        }
    }
    (masks, octs, k)
}

/// The traversal stack of a wide packet, kept by the caller across packets (a fresh array per
/// packet cost a 6.6 KB memset: 4% of a frustum frame's instructions).
pub(super) type PacketStack<const N: usize> = Vec<(u32, [f32; N], [f32; N])>;

impl KdTree {
    /// Traverses the lanes of `rays` in `mask` (which must share the direction octant `oct`,
    /// bit `k` = axis `k` negative) from node `start`, each lane with its interval
    /// `[t0, t1]` in `start`'s voxel (a lane with `t0 > t1` takes no part). Closer hits are
    /// merged into `best`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn packet_n<const N: usize>(
        &self,
        frame: &Frame,
        rays: &RayN<N>,
        pre: &RayPreN<N>,
        start: u32,
        mut t0: [f32; N],
        mut t1: [f32; N],
        mask: u32,
        oct: u8,
        best: &mut PacketHits<N>,
        stack: &mut PacketStack<N>,
        s: &mut Counters,
    ) {
        let neg = [0, 1, 2].map(|k| ((oct >> k) & 1) as u32);
        let inf = F32x4::splat(f32::INFINITY);
        let ninf = F32x4::splat(f32::NEG_INFINITY);
        // Lanes outside `mask` get empty intervals; every lane is clipped to its best hit.
        for i in 0..N {
            if mask >> i & 1 == 0 || t0[i] > t1[i].min(best.t[i]) {
                t0[i] = f32::INFINITY;
                t1[i] = f32::NEG_INFINITY;
            } else {
                t1[i] = t1[i].min(best.t[i]);
            }
        }
        stack.clear();
        let mut node = start;
        let lo_s = F32x4::splat(1.0 - SPLIT_PAD);
        let hi_s = F32x4::splat(1.0 + SPLIT_PAD);
        loop {
            let mut n = self.nodes[node as usize];
            while !n.is_leaf() {
                crate::count!(s, steps += 1);
                let a = n.axis();
                let split = F32x4::splat(n.split());
                let mut lo = [0.0f32; N];
                let mut hi = [0.0f32; N];
                let (mut near_m, mut far_m) = (0u32, 0u32);
                // Tried: `split − o_a` once per node when all lanes share the origin (camera
                // tiles): more instructions (611M vs 590M, wave 100K 512² frustum trace).
                for c in 0..N / 4 {
                    let ts = (split - ld(&rays.o[a], c)) * ld(&rays.inv_d[a], c);
                    let pa = ts * lo_s;
                    let pb = ts * hi_s;
                    let nan = ts.cmpne(ts);
                    let l = F32x4::select(nan, ninf, pa.min(pb));
                    let h = F32x4::select(nan, inf, pa.max(pb));
                    st(&mut lo, c, l);
                    st(&mut hi, c, h);
                    let (a0, a1) = (ld(&t0, c), ld(&t1, c));
                    let act = a0.cmple(a1);
                    near_m |= (act & a0.cmple(h)).bitmask() << (4 * c);
                    far_m |= (act & a1.cmpge(l)).bitmask() << (4 * c);
                }
                let near = n.child() + neg[a];
                let far = n.child() + 1 - neg[a];
                if near_m != 0 && far_m != 0 && stack.len() < STACK {
                    let mut ft0 = [0.0f32; N];
                    let ft1 = t1;
                    for c in 0..N / 4 {
                        st(&mut ft0, c, ld(&lo, c).max(ld(&t0, c)));
                        let v = ld(&hi, c).min(ld(&t1, c));
                        st(&mut t1, c, v);
                    }
                    stack.push((far, ft0, ft1));
                    node = near;
                } else if near_m != 0 || far_m == 0 {
                    for c in 0..N / 4 {
                        let v = ld(&hi, c).min(ld(&t1, c));
                        st(&mut t1, c, v);
                    }
                    node = near;
                } else {
                    for c in 0..N / 4 {
                        let v = ld(&lo, c).max(ld(&t0, c));
                        st(&mut t0, c, v);
                    }
                    node = far;
                }
                n = self.nodes[node as usize];
            }
            crate::count!(s, cells += 1);
            let refs = self.leaf_refs(&n);
            let mut tmax = [0.0f32; N];
            let mut testing = 0u32;
            for c in 0..N / 4 {
                let m = ld(&t0, c).cmple(ld(&t1, c));
                testing |= m.bitmask() << (4 * c);
                st(&mut tmax, c, F32x4::select(m, ld(&best.t, c), ninf));
            }
            crate::count!(s, tri_tests += refs.len() * testing.count_ones() as usize);
            if testing != 0 {
                leaf_n(frame, refs, (rays, pre), &mut tmax, best);
            }
            // Pop the next cell that some lane still needs.
            loop {
                let Some((nn, a, b)) = stack.pop() else {
                    return;
                };
                let mut any = 0u32;
                for c in 0..N / 4 {
                    let a4 = ld(&a, c);
                    let b4 = ld(&best.t, c).min(ld(&b, c));
                    let keep = a4.cmple(b4);
                    any |= keep.bitmask();
                    st(&mut t0, c, F32x4::select(keep, a4, inf));
                    st(&mut t1, c, F32x4::select(keep, b4, ninf));
                }
                if any != 0 {
                    node = nn;
                    break;
                }
            }
        }
    }
}

/// Tests the lanes of `pre` against a leaf's triangles (lane `i` accepts `t <= tmax[i]`;
/// `-inf` disables it), merging closer hits into `best`.
#[inline(always)]
fn leaf_n<const N: usize>(
    frame: &Frame,
    refs: &[u32],
    (rays, pre): (&RayN<N>, &RayPreN<N>),
    tmax: &mut [f32; N],
    best: &mut PacketHits<N>,
) {
    for &tri in refs {
        let [a, b, c] = frame.tri(tri);
        let h = intersect_tri_n(pre, a, b, c, tmax);
        let mut m = h.hit;
        if m != 0 {
            m = keep_lanes(frame, tri, [a, b, c], m, |i| rays.lane_ray(i));
        }
        while m != 0 {
            let i = m.trailing_zeros() as usize;
            m &= m - 1;
            let t = h.t[i];
            if t < best.t[i] || (t == best.t[i] && tri < best.tri[i]) {
                best.t[i] = t;
                best.tri[i] = tri;
                best.u[i] = h.u[i];
                best.v[i] = h.v[i];
                tmax[i] = t;
            }
        }
    }
}
