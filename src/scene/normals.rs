//! Shading normals of a frame, one per vertex: the file's where the scene's animation carries
//! them ([`Animation::normal_meshes`](super::Animation::normal_meshes), skinned and morphed like
//! the positions), and area-weighted vertex normals for every other mesh.
//!
//! **Area-weighted normals** (Max, "Weights for computing vertex normals from facet normals",
//! JGT 4(2), 1999, the area-weighted variant): `n(v) = normalize(Σ (v₁ − v₀) × (v₂ − v₀))` over
//! the triangles around `v`; the cross product is twice the triangle's area along its normal.
//! Vertices shared by the triangles of a smooth surface get a smooth normal; a mesh whose data
//! split its vertices at creases (flat shading) keeps its face normals, which is the geometric
//! normal. A loader that split vertices for their texture coordinates welds the copies back
//! ([`Animation::normal_weld`](super::Animation::normal_weld)) so the seam stays smooth.
//! Triangles with a non-finite vertex are left out.

use super::{Frame, Scene};
use glam::Vec3A;

/// Writes the shading normal of every vertex of `frame` (a frame of `scene`) into `out`
/// (resized and reused): the file's for the meshes that have them, area-weighted ones for the
/// others (see the module docs). A vertex no triangle uses gets zero.
pub(crate) fn shading_normals(scene: &Scene, frame: &Frame, out: &mut Vec<Vec3A>) {
    let n = frame.positions().len();
    out.clear();
    out.resize(n, Vec3A::ZERO);
    let anim = scene.animation();
    let from_file = anim.normal_meshes();
    let computed = |m: usize| from_file.and_then(|f| f.get(m).copied()) != Some(true);
    if (0..scene.meshes().len()).any(computed) {
        let weld = anim.normal_weld().filter(|w| w.len() == n);
        let slot = |v: u32| {
            weld.and_then(|w| w.get(v as usize))
                .filter(|&&s| (s as usize) < n)
                .map_or(v, |&s| s) as usize
        };
        let pos = frame.positions();
        for (m, mesh) in scene.meshes().iter().enumerate() {
            if !computed(m) {
                continue;
            }
            let tris = frame
                .triangles()
                .get(mesh.tris.start as usize..mesh.tris.end as usize)
                .unwrap_or(&[]);
            for t in tris {
                let [a, b, c] = t.map(|i| pos[i as usize]);
                let nt = (b - a).cross(c - a);
                if nt.is_finite() {
                    for &i in t {
                        out[slot(i)] += nt;
                    }
                }
            }
        }
        let verts = |m: usize| {
            let r = &scene.meshes()[m].verts;
            (r.start as usize).min(n)..(r.end as usize).min(n)
        };
        let meshes = (0..scene.meshes().len()).filter(|&m| computed(m));
        for m in meshes.clone() {
            for o in &mut out[verts(m)] {
                *o = o.normalize_or_zero();
            }
        }
        if weld.is_some() {
            for m in meshes {
                for v in verts(m) {
                    let s = slot(v as u32);
                    if s != v {
                        out[v] = out[s];
                    }
                }
            }
        }
    }
    if from_file.is_some() && anim.vertex_count() == n {
        anim.evaluate_normals(frame.time(), out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Animation, CameraTrack, Mesh, MotionKind, StaticPositions};
    use std::sync::Arc;

    /// Two meshes: a flat quad split into two triangles along its diagonal with vertex 3 a copy
    /// of vertex 0 (welded), and one triangle whose normal comes from its "file".
    struct Fake {
        pos: StaticPositions,
        weld: Vec<u32>,
    }
    impl Animation for Fake {
        fn vertex_count(&self) -> usize {
            self.pos.vertex_count()
        }
        fn evaluate(&self, t: f32, out: &mut [Vec3A]) {
            self.pos.evaluate(t, out)
        }
        fn motion(&self) -> MotionKind {
            MotionKind::Static
        }
        fn normal_meshes(&self) -> Option<&[bool]> {
            Some(&[false, true])
        }
        fn evaluate_normals(&self, _t: f32, out: &mut [Vec3A]) {
            out[5..8].fill(Vec3A::X);
        }
        fn normal_weld(&self) -> Option<&[u32]> {
            Some(&self.weld)
        }
    }

    /// The welded copy shares its original's smooth normal, the tilted quad's normal is the
    /// area-weighted mean, and the file's mesh keeps the file's normals.
    #[test]
    fn file_normals_win_and_welded_copies_share_the_computed_normal() {
        let p = vec![
            Vec3A::new(0.0, 0.0, 0.0),
            Vec3A::new(1.0, 0.0, 0.0),
            Vec3A::new(1.0, 1.0, 0.0),
            Vec3A::new(0.0, 0.0, 0.0),
            Vec3A::new(0.0, 1.0, 1.0),
            Vec3A::new(5.0, 0.0, 0.0),
            Vec3A::new(6.0, 0.0, 0.0),
            Vec3A::new(5.0, 1.0, 0.0),
        ];
        let tris = vec![[0, 1, 2], [3, 2, 4], [5, 6, 7]];
        let anim = Arc::new(Fake {
            pos: StaticPositions(p),
            weld: vec![0, 1, 2, 0, 4, 5, 6, 7],
        });
        let mesh = |name: &str, tris: std::ops::Range<u32>, verts: std::ops::Range<u32>| Mesh {
            name: name.into(),
            color: [1.0; 3],
            tris,
            verts,
        };
        let scene = Scene::new(
            "t",
            vec![mesh("quad", 0..2, 0..5), mesh("file", 2..3, 5..8)],
            tris,
            anim,
            CameraTrack::Fixed(crate::scene::Camera::framing(
                &crate::math::Aabb::EMPTY,
                Vec3A::Z,
                40.0,
            )),
            (0.0, 0.0),
            30.0,
        )
        .unwrap();
        let frame = scene.frame();
        let mut n = Vec::new();
        shading_normals(&scene, &frame, &mut n);
        // Triangle 0 has normal +z (area ½); triangle 1 (0,0,0),(1,1,0),(0,1,1) has
        // (1,1,0)×(0,1,1) = (1,−1,1) (area √3/2): vertex 0 and its copy 3 get their sum.
        let want = (Vec3A::Z + Vec3A::new(1.0, -1.0, 1.0)).normalize();
        assert!((n[0] - want).length() < 1e-6, "{:?}", n[0]);
        assert_eq!(n[3], n[0]);
        assert_eq!(n[1], Vec3A::Z);
        assert_eq!(&n[5..8], &[Vec3A::X; 3]);
    }
}
