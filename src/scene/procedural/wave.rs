//! `wave`: a square sheet of `n × n` quads with a travelling wave
//! `y = a·sin(k·(x·cos θ + z·sin θ) − ω·t) · (0.6 + 0.4·cos(k₂·z + ω₂·t))`.

use crate::error::Result;
use crate::scene::{Animation, Camera, CameraTrack, Mesh, MotionKind, Scene};
use glam::Vec3A;
use std::sync::Arc;

struct Wave {
    n: u32,
}

impl Animation for Wave {
    fn vertex_count(&self) -> usize {
        ((self.n + 1) * (self.n + 1)) as usize
    }
    fn evaluate(&self, t: f32, out: &mut [Vec3A]) {
        let n1 = self.n + 1;
        let inv = 2.0 / self.n as f32;
        let (c, s) = (0.5f32.cos(), 0.5f32.sin());
        for j in 0..n1 {
            let z = -1.0 + j as f32 * inv;
            let env = 0.6 + 0.4 * (3.0 * z + 1.3 * t).cos();
            let row = &mut out[(j * n1) as usize..((j + 1) * n1) as usize];
            for (i, o) in row.iter_mut().enumerate() {
                let x = -1.0 + i as f32 * inv;
                let y = 0.12 * (7.0 * (x * c + z * s) - 4.0 * t).sin() * env;
                *o = Vec3A::new(x, y, z);
            }
        }
    }
    fn motion(&self) -> MotionKind {
        MotionKind::Deforming
    }
}

pub(crate) fn build(triangles: usize) -> Result<Scene> {
    let n = ((triangles as f64 / 2.0).sqrt().round() as u32).max(2);
    let n1 = n + 1;
    let mut tris = Vec::with_capacity((2 * n * n) as usize);
    for j in 0..n {
        for i in 0..n {
            let a = j * n1 + i;
            let (b, c, d) = (a + 1, a + n1, a + n1 + 1);
            tris.push([a, c, b]);
            tris.push([b, c, d]);
        }
    }
    let nt = tris.len() as u32;
    let anim = Wave { n };
    let nv = anim.vertex_count() as u32;
    Scene::new(
        "wave",
        vec![Mesh {
            name: "sheet".into(),
            color: [0.35, 0.55, 0.9],
            tris: 0..nt,
            verts: 0..nv,
        }],
        tris,
        Arc::new(anim),
        CameraTrack::Fixed(Camera {
            eye: Vec3A::new(0.0, 1.6, 2.0),
            target: Vec3A::new(0.0, -0.1, 0.0),
            up: Vec3A::Y,
            vfov_deg: 50.0,
            ortho: None,
        }),
        (0.0, 2.0),
        24.0,
    )
}
