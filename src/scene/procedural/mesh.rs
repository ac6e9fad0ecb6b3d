//! Tessellation helpers shared by the procedural scenes.

use glam::Vec3A;

/// A UV sphere of unit radius with `seg` segments and `rings` rings: `2·seg·(rings−1)`
/// triangles, closed (poles are fans around one vertex). Outward winding.
pub(crate) fn uv_sphere(seg: u32, rings: u32) -> (Vec<Vec3A>, Vec<[u32; 3]>) {
    let seg = seg.max(3);
    let rings = rings.max(2);
    let mut p = vec![Vec3A::Y];
    for r in 1..rings {
        let th = std::f32::consts::PI * r as f32 / rings as f32;
        for s in 0..seg {
            let ph = std::f32::consts::TAU * s as f32 / seg as f32;
            p.push(Vec3A::new(
                th.sin() * ph.cos(),
                th.cos(),
                th.sin() * ph.sin(),
            ));
        }
    }
    p.push(Vec3A::NEG_Y);
    let south = p.len() as u32 - 1;
    let ring = |r: u32, s: u32| 1 + (r - 1) * seg + s % seg;
    let mut t = Vec::new();
    for s in 0..seg {
        t.push([0, ring(1, s + 1), ring(1, s)]);
    }
    for r in 1..rings - 1 {
        for s in 0..seg {
            let (a, b, c, d) = (
                ring(r, s),
                ring(r, s + 1),
                ring(r + 1, s),
                ring(r + 1, s + 1),
            );
            t.push([a, b, d]);
            t.push([a, d, c]);
        }
    }
    for s in 0..seg {
        t.push([south, ring(rings - 1, s), ring(rings - 1, s + 1)]);
    }
    (p, t)
}

/// `(seg, rings)` of a UV sphere with about `n` triangles (`rings = seg / 2`).
pub(crate) fn sphere_res(n: usize) -> (u32, u32) {
    // 2·seg·(seg/2 − 1) ≈ seg² − 2·seg = n
    let seg = ((1.0 + (1.0 + n as f64).sqrt()).round() as u32).max(4);
    (seg, (seg / 2).max(2))
}
