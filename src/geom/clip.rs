//! The bounds of a triangle clipped to a box: Sutherland–Hodgman polygon clipping (Sutherland &
//! Hodgman, "Reentrant Polygon Clipping", CACM 17(1), 1974) against the box's six planes.
//!
//! Each plane `x_a = p` keeps the polygon's part on the box's side: walking the edges `(A, B)`,
//! `A` is kept when inside, and an edge crossing the plane adds the point
//! `A + (B − A)·(p − A_a)/(B_a − A_a)` with its `a` coordinate set to `p` exactly. A triangle
//! clipped by six planes has at most 9 vertices. The clip runs in f64; the polygon's box is
//! rounded outwards to f32 ([`round_down`], [`round_up`]) and intersected with the box, so it
//! holds the exact clipped triangle and never leaves the box (the kd-tree's "perfect splits").

use super::round::{round_down, round_up};
use crate::math::Aabb;
use glam::{DVec3, Vec3A};

/// Sutherland–Hodgman clip of a triangle against the six planes of the closed `voxel`, in f64;
/// the polygon's bounds are rounded outwards to f32 and intersected with the voxel.
pub(crate) fn clip_triangle(tri: [Vec3A; 3], voxel: &Aabb) -> Option<Aabb> {
    let mut poly: [DVec3; 9] = [DVec3::ZERO; 9];
    let mut tmp: [DVec3; 9] = [DVec3::ZERO; 9];
    let mut n = 3;
    for (k, v) in tri.iter().enumerate() {
        poly[k] = v.as_dvec3();
    }
    let lo = tri[0].min(tri[1]).min(tri[2]);
    let hi = tri[0].max(tri[1]).max(tri[2]);
    for axis in 0..3 {
        for side in 0..2 {
            // A plane the whole triangle lies on the inner side of leaves the polygon as it is
            // (the same vertices in the same order): skip it.
            if (side == 0 && lo[axis] >= voxel.min[axis])
                || (side == 1 && hi[axis] <= voxel.max[axis])
            {
                continue;
            }
            let (plane, keep_above) = if side == 0 {
                (voxel.min[axis] as f64, true)
            } else {
                (voxel.max[axis] as f64, false)
            };
            let inside = |p: &DVec3| {
                if keep_above {
                    p[axis] >= plane
                } else {
                    p[axis] <= plane
                }
            };
            let mut m = 0;
            for j in 0..n {
                let a = poly[j];
                let b = poly[(j + 1) % n];
                let (ia, ib) = (inside(&a), inside(&b));
                if ia {
                    tmp[m] = a;
                    m += 1;
                }
                if ia != ib && m < 9 {
                    let t = (plane - a[axis]) / (b[axis] - a[axis]);
                    let mut p = a + (b - a) * t;
                    p[axis] = plane;
                    tmp[m] = p;
                    m += 1;
                }
            }
            n = m;
            if n == 0 {
                return None;
            }
            std::mem::swap(&mut poly, &mut tmp);
        }
    }
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    for p in &poly[..n] {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let b = Aabb::new(
        Vec3A::new(round_down(lo.x), round_down(lo.y), round_down(lo.z)),
        Vec3A::new(round_up(hi.x), round_up(hi.y), round_up(hi.z)),
    )
    .intersection(*voxel);
    b.is_valid().then_some(b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::tri_box::tri_box_overlap;
    use crate::scene::procedural::Rng;

    /// The clipped box lies in the voxel and holds every sampled point of the triangle that
    /// lies in the voxel; a triangle whose clip is empty does not overlap the voxel, one whose
    /// clip is not empty does (the separating-axis test, in f64), at several scales and far
    /// from the origin.
    #[test]
    fn the_clip_holds_the_triangle_inside_the_voxel() {
        let mut rng = Rng::new(5);
        let (mut some, mut none) = (0, 0);
        for n in 0..4000 {
            let scale = [1e-3f32, 1.0, 1e3][n % 3];
            let shift = if n % 4 == 0 { 1e4 * scale } else { 0.0 };
            let mut p = |w: f32| {
                Vec3A::new(rng.range(-w, w), rng.range(-w, w), rng.range(-w, w)) * scale
                    + Vec3A::splat(shift)
            };
            let tri = [p(2.0), p(2.0), p(2.0)];
            let (c, e) = (p(1.0), p(1.0).abs());
            let voxel = Aabb::new(c - e, c + e);
            let (lo, hi) = (voxel.min.as_dvec3(), voxel.max.as_dvec3());
            let td = tri.map(|v| v.as_dvec3());
            let overlap = tri_box_overlap((lo + hi) * 0.5, (hi - lo) * 0.5, td[0], td[1], td[2]);
            let Some(b) = clip_triangle(tri, &voxel) else {
                none += 1;
                assert!(
                    !overlap,
                    "{tri:?} {voxel:?}: empty clip of an overlapping triangle"
                );
                continue;
            };
            some += 1;
            assert!(
                overlap,
                "{tri:?} {voxel:?}: clip of a triangle beside the voxel"
            );
            assert!(voxel.min.cmple(b.min).all() && b.max.cmple(voxel.max).all());
            let (bl, bh) = (b.min.as_dvec3(), b.max.as_dvec3());
            for s in 0..=12 {
                for w in 0..=12 - s {
                    let (bs, bw) = (s as f64 / 12.0, w as f64 / 12.0);
                    let q = td[0] * (1.0 - bs - bw) + td[1] * bs + td[2] * bw;
                    if lo.cmple(q).all() && q.cmple(hi).all() {
                        let tol = 1e-12 * (1.0 + q.abs().max_element());
                        assert!(
                            (bl - tol).cmple(q).all() && q.cmple(bh + tol).all(),
                            "{q:?} outside {b:?}"
                        );
                    }
                }
            }
        }
        assert!(some > 300 && none > 300, "{some} {none}");
    }
}
