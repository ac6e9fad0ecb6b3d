//! The 4-wide node of the BVH and its box tests.
//!
//! A [`Node4`] holds the boxes of its four children in structure-of-arrays form (one [`F32x4`]
//! per axis and bound, so one ray meets all four boxes in one 4-lane slab test) and their links:
//! an inner child is a node index, a leaf child a range of the leaf-ordered triangle arrays, an
//! empty slot the inverted box `[+inf, -inf]` (missed by every sign-selected slab test).
//!
//! The slab test is the robust inclusive form of [`Aabb::intersect_ray`] with the near and far
//! planes picked once per ray from the sign bits of `1/d` (Williams et al. 2005; the same test as
//! [`slab4_signs`](crate::simd::slab4_signs)): `t0 = max(t_near, t0)`, `t1 = min(t_far·g, t1)`
//! with `g = 1 + 2γ(3)` (pbrt-v4, Ize 2013), NaN from `0·inf` swallowed by the running interval.

use crate::math::{Aabb, Ray, ENTRY_PAD, SLAB_EXIT_SCALE};
use crate::simd::F32x4;

/// A link of an empty slot.
pub(crate) const EMPTY: u32 = u32::MAX;

/// Four children's boxes (SoA) and links. 128 bytes, two cache lines.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub(crate) struct Node4 {
    /// `bmin[axis][child]`.
    pub bmin: [[f32; 4]; 3],
    /// `bmax[axis][child]`.
    pub bmax: [[f32; 4]; 3],
    /// Inner child: node index; leaf child: first index into the leaf-ordered arrays; empty
    /// slot: [`EMPTY`].
    pub link: [u32; 4],
    /// Triangles of a leaf child; 0 for an inner child or an empty slot.
    pub count: [u32; 4],
}

impl Default for Node4 {
    fn default() -> Self {
        Self {
            bmin: [[f32::INFINITY; 4]; 3],
            bmax: [[f32::NEG_INFINITY; 4]; 3],
            link: [EMPTY; 4],
            count: [0; 4],
        }
    }
}

impl Node4 {
    /// The box of child `j`.
    #[inline]
    pub(crate) fn child_box(&self, j: usize) -> Aabb {
        Aabb {
            min: glam::Vec3A::new(self.bmin[0][j], self.bmin[1][j], self.bmin[2][j]),
            max: glam::Vec3A::new(self.bmax[0][j], self.bmax[1][j], self.bmax[2][j]),
        }
    }

    /// Sets the box of child `j`.
    #[inline]
    pub(crate) fn set_box(&mut self, j: usize, b: &Aabb) {
        for a in 0..3 {
            self.bmin[a][j] = b.min[a];
            self.bmax[a][j] = b.max[a];
        }
    }

    /// The union of the four children's boxes (empty slots add nothing).
    #[inline]
    pub(crate) fn bounds(&self) -> Aabb {
        let lo = |a: usize| F32x4::from_array(self.bmin[a]).hmin();
        let hi = |a: usize| F32x4::from_array(self.bmax[a]).hmax();
        Aabb {
            min: glam::Vec3A::new(lo(0), lo(1), lo(2)),
            max: glam::Vec3A::new(hi(0), hi(1), hi(2)),
        }
    }

    /// The four children's boxes relative to `o`: `bmin − o`, `bmax − o` per axis and child
    /// (the differences every slab test of a ray from `o` starts with).
    #[inline(always)]
    pub(crate) fn relative(&self, o: glam::Vec3A) -> RelBoxes {
        let rel = |b: &[[f32; 4]; 3]| {
            [0, 1, 2].map(|a| (F32x4::from_array(b[a]) - F32x4::splat(o[a])).to_array())
        };
        RelBoxes {
            lo: rel(&self.bmin),
            hi: rel(&self.bmax),
        }
    }

    /// Bit `j` set when slot `j` holds a child.
    #[inline(always)]
    pub(crate) fn occupied(&self) -> u32 {
        (0..4).fold(0, |m, j| m | ((self.link[j] != EMPTY) as u32) << j)
    }

    /// True when child `j` is a leaf.
    #[inline(always)]
    pub(crate) fn is_leaf(&self, j: usize) -> bool {
        self.count[j] != 0
    }
}

/// A node's four boxes minus an origin, SoA (`lo[axis][child]`), as [`Node4::relative`] gives
/// them.
#[derive(Clone, Copy, Debug)]
pub(crate) struct RelBoxes {
    pub lo: [[f32; 4]; 3],
    pub hi: [[f32; 4]; 3],
}

/// One ray prepared for the 4-wide slab test: origin and `1/d` splatted, near-plane side per
/// axis from the sign bit of `1/d`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SlabRay {
    o: [F32x4; 3],
    inv: [F32x4; 3],
    neg: [bool; 3],
    t_min: F32x4,
}

impl SlabRay {
    /// Prepares `ray` (which must be valid).
    #[inline]
    pub(crate) fn new(ray: &Ray) -> Self {
        let inv = ray.inv_dir();
        Self {
            o: [0, 1, 2].map(|a| F32x4::splat(ray.origin[a])),
            inv: [0, 1, 2].map(|a| F32x4::splat(inv[a])),
            neg: [0, 1, 2].map(|a| inv[a].is_sign_negative()),
            t_min: F32x4::splat(ray.t_min),
        }
    }

    /// The ray against the four boxes of `n` with upper bound `t_max` (a closest hit so far,
    /// padded by [`ENTRY_PAD`] so that no triangle hit at or before it is pruned): bit `j` of
    /// the mask set when child `j`'s box is met, and each child's entry distance.
    #[inline(always)]
    pub(crate) fn test(&self, n: &Node4, t_max: f32) -> (u32, F32x4) {
        let g = F32x4::splat(SLAB_EXIT_SCALE);
        let mut t0 = self.t_min;
        let mut t1 = F32x4::splat(t_max * ENTRY_PAD);
        for a in 0..3 {
            let (near, far) = if self.neg[a] {
                (&n.bmax[a], &n.bmin[a])
            } else {
                (&n.bmin[a], &n.bmax[a])
            };
            let tn = (F32x4::from_array(*near) - self.o[a]) * self.inv[a];
            let tf = (F32x4::from_array(*far) - self.o[a]) * self.inv[a];
            t0 = tn.max(t0);
            t1 = (tf * g).min(t1);
        }
        (t0.cmple(t1).bitmask(), t0)
    }
}

/// Scalar twin of [`SlabRay::test`] for one child: [`Aabb::intersect_ray`] of `ray` over
/// `[t_min, t_max · ENTRY_PAD]` (equal on every valid box; an empty slot is missed).
#[cfg(test)]
pub(crate) fn slab_scalar(n: &Node4, j: usize, ray: &Ray, t_max: f32) -> Option<f32> {
    if n.link[j] == EMPTY {
        return None;
    }
    n.child_box(j)
        .intersect_ray(&ray.with_range(ray.t_min, t_max * ENTRY_PAD))
        .map(|(t0, _)| t0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::procedural::Rng;
    use glam::Vec3A;

    /// Coordinates that stress the test: ±0, ±inf, NaN, denormals, huge and ordinary values.
    fn adversarial(rng: &mut Rng) -> f32 {
        const SPECIAL: [f32; 9] = [
            0.0,
            -0.0,
            f32::INFINITY,
            f32::NEG_INFINITY,
            1e-40,
            -1e-40,
            1e30,
            1.0,
            -1.0,
        ];
        if rng.f32() < 0.3 {
            SPECIAL[rng.below(SPECIAL.len() as u64) as usize]
        } else {
            rng.range(-3.0, 3.0)
        }
    }

    fn node(rng: &mut Rng, special: bool) -> Node4 {
        let mut n = Node4::default();
        for j in 0..4 {
            if rng.f32() < 0.15 {
                continue; // empty slot
            }
            let mut p = [0.0f32; 6];
            for x in &mut p {
                *x = if special {
                    adversarial(rng).clamp(-1e30, 1e30)
                } else {
                    rng.range(-2.0, 2.0)
                };
            }
            let a = Vec3A::new(p[0], p[1], p[2]);
            let b = Vec3A::new(p[3], p[4], p[5]);
            n.set_box(j, &Aabb::new(a.min(b), a.max(b)));
            n.link[j] = j as u32;
            n.count[j] = (j % 2) as u32;
        }
        n
    }

    /// The 4-wide slab test equals the scalar `Aabb::intersect_ray` child by child: the same
    /// hit bits and entry distances, on random and adversarial rays and boxes.
    #[test]
    fn slab4_matches_scalar_twin() {
        let mut rng = Rng::new(17);
        for i in 0..20_000 {
            let special = i % 2 == 1;
            let n = node(&mut rng, special);
            let v = |rng: &mut Rng| {
                if special {
                    Vec3A::new(adversarial(rng), adversarial(rng), adversarial(rng))
                } else {
                    Vec3A::new(
                        rng.range(-4.0, 4.0),
                        rng.range(-4.0, 4.0),
                        rng.range(-4.0, 4.0),
                    )
                }
            };
            let ray = Ray::new(v(&mut rng), v(&mut rng));
            if !ray.is_valid() {
                continue;
            }
            let t_max = if rng.f32() < 0.5 {
                f32::INFINITY
            } else {
                rng.range(0.0, 5.0)
            };
            let (mask, t0) = SlabRay::new(&ray).test(&n, t_max);
            let mask = mask & n.occupied();
            for j in 0..4 {
                let want = slab_scalar(&n, j, &ray, t_max);
                assert_eq!(
                    mask >> j & 1 != 0,
                    want.is_some(),
                    "{ray:?} {n:?} child {j}"
                );
                if let Some(w) = want {
                    assert_eq!(t0.lane(j), w, "{ray:?} child {j}");
                }
            }
        }
    }

    /// Empty slots are missed by every ray, even without the occupancy mask.
    #[test]
    fn empty_slots_never_hit() {
        let n = Node4::default();
        let mut rng = Rng::new(4);
        for _ in 0..1000 {
            let o = Vec3A::new(adversarial(&mut rng), adversarial(&mut rng), 0.5);
            let d = Vec3A::new(adversarial(&mut rng), adversarial(&mut rng), -1.0);
            let ray = Ray::new(o, d);
            if ray.is_valid() {
                assert_eq!(SlabRay::new(&ray).test(&n, f32::INFINITY).0, 0);
            }
        }
    }
}
