//! `explode`: a closed UV sphere whose triangles fly apart after `t = 0.2`, each along its own
//! normal with its own speed, spinning about its centroid: incoherent motion, the hard case for
//! every structure that assumes coherent motion. Vertices are not shared between triangles, but
//! at `t ≤ 0.2` coincident vertices have bit-identical positions, so the sphere is closed.

use super::mesh::{sphere_res, uv_sphere};
use super::Rng;
use crate::error::Result;
use crate::scene::{Animation, Camera, CameraTrack, Mesh, MotionKind, Scene};
use glam::{Mat3A, Vec3A};
use std::sync::Arc;

const START: f32 = 0.2;

struct Piece {
    centroid: Vec3A,
    dir: Vec3A,
    speed: f32,
    axis: Vec3A,
    spin: f32,
}

struct Explode {
    rest: Vec<Vec3A>,
    pieces: Vec<Piece>,
}

impl Animation for Explode {
    fn vertex_count(&self) -> usize {
        self.rest.len()
    }
    fn evaluate(&self, t: f32, out: &mut [Vec3A]) {
        let dt = (t - START).max(0.0);
        if dt == 0.0 || !dt.is_finite() {
            out.copy_from_slice(&self.rest);
            return;
        }
        for ((o, r), p) in out.chunks_mut(3).zip(self.rest.chunks(3)).zip(&self.pieces) {
            let rot = Mat3A::from_axis_angle(p.axis.into(), p.spin * dt);
            let c = p.centroid + p.dir * (p.speed * dt);
            for k in 0..3 {
                o[k] = c + rot * (r[k] - p.centroid);
            }
        }
    }
    fn motion(&self) -> MotionKind {
        MotionKind::Incoherent
    }
}

pub(crate) fn build(triangles: usize, seed: u64) -> Result<Scene> {
    let (seg, rings) = sphere_res(triangles);
    let (p, t) = uv_sphere(seg, rings);
    let mut rng = Rng::new(seed);
    let mut rest = Vec::with_capacity(t.len() * 3);
    let mut pieces = Vec::with_capacity(t.len());
    let mut tris = Vec::with_capacity(t.len());
    for tri in &t {
        let v = tri.map(|i| p[i as usize]);
        let centroid = (v[0] + v[1] + v[2]) / 3.0;
        let b = rest.len() as u32;
        rest.extend_from_slice(&v);
        tris.push([b, b + 1, b + 2]);
        pieces.push(Piece {
            centroid,
            dir: (centroid.normalize_or(Vec3A::Y) + rng.unit_vec() * 0.3).normalize_or(Vec3A::Y),
            speed: rng.range(0.3, 1.5),
            axis: rng.unit_vec(),
            spin: rng.range(-8.0, 8.0),
        });
    }
    let nt = tris.len() as u32;
    let nv = rest.len() as u32;
    Scene::new(
        "explode",
        vec![Mesh {
            name: "shell".into(),
            color: [0.95, 0.75, 0.3],
            tris: 0..nt,
            verts: 0..nv,
        }],
        tris,
        Arc::new(Explode { rest, pieces }),
        CameraTrack::Fixed(Camera {
            eye: Vec3A::new(0.0, 1.2, 4.2),
            target: Vec3A::ZERO,
            up: Vec3A::Y,
            vfov_deg: 50.0,
            ortho: None,
        }),
        (0.0, 2.0),
        24.0,
    )
}
