//! `marbles`: rigid UV spheres bouncing on a floor (the seed's "Marbles"). Each marble moves
//! by `p(t) = R(ω·t)·r·p₀ + c(t)` with `c_y(t) = r + h·|sin(π·f·t + φ)|` and a horizontal drift
//! reflected at the walls of the box `[−1, 1]²`.

use super::mesh::{sphere_res, uv_sphere};
use super::Rng;
use crate::error::Result;
use crate::scene::{Animation, Camera, CameraTrack, Mesh, MotionKind, Scene};
use glam::{Mat3A, Vec3A};
use std::sync::Arc;

struct Marble {
    radius: f32,
    start: Vec3A,
    vel: Vec3A,
    height: f32,
    freq: f32,
    phase: f32,
    axis: Vec3A,
    spin: f32,
}

struct Marbles {
    unit: Vec<Vec3A>,
    marbles: Vec<Marble>,
}

/// Reflects `x` into `[-1, 1]` (a triangle wave), so drifting marbles bounce off the walls.
fn reflect(x: f32) -> f32 {
    let y = (x + 1.0).rem_euclid(4.0);
    if y < 2.0 {
        y - 1.0
    } else {
        3.0 - y
    }
}

impl Animation for Marbles {
    fn vertex_count(&self) -> usize {
        4 + self.unit.len() * self.marbles.len()
    }
    fn evaluate(&self, t: f32, out: &mut [Vec3A]) {
        let (floor, rest) = out.split_at_mut(4);
        floor.copy_from_slice(&[
            Vec3A::new(-1.3, 0.0, -1.3),
            Vec3A::new(1.3, 0.0, -1.3),
            Vec3A::new(1.3, 0.0, 1.3),
            Vec3A::new(-1.3, 0.0, 1.3),
        ]);
        for (m, chunk) in self.marbles.iter().zip(rest.chunks_mut(self.unit.len())) {
            let lim = 1.0 - m.radius;
            let c = Vec3A::new(
                reflect((m.start.x + m.vel.x * t) / lim) * lim,
                m.radius + m.height * (std::f32::consts::PI * m.freq * t + m.phase).sin().abs(),
                reflect((m.start.z + m.vel.z * t) / lim) * lim,
            );
            let r = Mat3A::from_axis_angle(m.axis.into(), m.spin * t) * m.radius;
            for (o, &p) in chunk.iter_mut().zip(&self.unit) {
                *o = r * p + c;
            }
        }
    }
    fn motion(&self) -> MotionKind {
        MotionKind::Rigid
    }
}

pub(crate) fn build(triangles: usize, seed: u64) -> Result<Scene> {
    // About 16..=2000 marbles; each sphere has at least ~60 triangles.
    let count = (triangles / 600).clamp(16, 2000).min(triangles / 60).max(1);
    let (seg, rings) = sphere_res((triangles - 2) / count);
    let (unit, sphere) = uv_sphere(seg, rings);
    let mut rng = Rng::new(seed);
    let base_r = (0.9 / (count as f32).sqrt()).min(0.25);
    let marbles: Vec<Marble> = (0..count)
        .map(|_| {
            let radius = base_r * rng.range(0.6, 1.0);
            Marble {
                radius,
                start: Vec3A::new(rng.range(-1.0, 1.0), 0.0, rng.range(-1.0, 1.0)),
                vel: Vec3A::new(rng.range(-0.4, 0.4), 0.0, rng.range(-0.4, 0.4)),
                height: rng.range(0.2, 0.7),
                freq: rng.range(0.6, 1.4),
                phase: rng.range(0.0, std::f32::consts::PI),
                axis: rng.unit_vec(),
                spin: rng.range(-3.0, 3.0),
            }
        })
        .collect();
    let mut tris = vec![[0, 2, 1], [0, 3, 2]];
    let nv = unit.len() as u32;
    for m in 0..count as u32 {
        let base = 4 + m * nv;
        tris.extend(sphere.iter().map(|t| t.map(|i| i + base)));
    }
    let anim = Marbles { unit, marbles };
    let nvt = anim.vertex_count() as u32;
    let nt = tris.len() as u32;
    Scene::new(
        "marbles",
        vec![
            Mesh {
                name: "floor".into(),
                color: [0.8, 0.8, 0.75],
                tris: 0..2,
                verts: 0..4,
            },
            Mesh {
                name: "marbles".into(),
                color: [0.9, 0.4, 0.3],
                tris: 2..nt,
                verts: 4..nvt,
            },
        ],
        tris,
        Arc::new(anim),
        CameraTrack::Fixed(Camera {
            eye: Vec3A::new(0.0, 1.9, 2.3),
            target: Vec3A::new(0.0, 0.25, 0.0),
            up: Vec3A::Y,
            vfov_deg: 50.0,
            ortho: None,
        }),
        (0.0, 2.0),
        24.0,
    )
}
