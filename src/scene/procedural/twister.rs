//! `twister`: five articulated chains ("fingers") of `J` cylinder bones standing on a palm
//! circle, bending at the joints with linear-blend skinning (`p = Σ wⱼ·Mⱼ·Bⱼ⁻¹·p₀`, weights
//! blended linearly within a band around each joint): the seed's articulated "Hand"/"Toys" case.

use crate::error::Result;
use crate::scene::{Animation, Camera, CameraTrack, Mesh, MotionKind, Scene};
use glam::{Affine3A, Vec3, Vec3A};
use std::sync::Arc;

const CHAINS: usize = 5;
const BONES: usize = 4;
const BONE_LEN: f32 = 0.3;
const RADIUS: f32 = 0.07;
/// Half width of the blend band around each joint, in units of the bone length.
const BLEND: f32 = 0.25;

#[derive(Clone, Copy)]
struct SkinVert {
    rest: Vec3A,
    chain: u8,
    b0: u8,
    b1: u8,
    w0: f32,
}

struct Twister {
    verts: Vec<SkinVert>,
}

/// The root transform of chain `c`: on a circle of radius 0.3, tilted outwards.
fn chain_root(c: usize) -> Affine3A {
    let a = std::f32::consts::TAU * c as f32 / CHAINS as f32;
    let base = Vec3::new(0.3 * a.cos(), 0.0, 0.3 * a.sin());
    let out = Vec3::new(a.cos(), 0.0, a.sin());
    let tilt_axis = Vec3::Y.cross(out).normalize();
    Affine3A::from_translation(base) * Affine3A::from_axis_angle(tilt_axis, 0.35)
}

/// Joint angle of bone `j` of chain `c` at time `t`.
fn joint_angle(c: usize, j: usize, t: f32) -> f32 {
    let base = if j == 0 { 0.4 } else { 0.7 };
    base * (std::f32::consts::PI * t * 0.9 + c as f32 * 1.1 + j as f32 * 0.6).sin()
}

/// Skinning matrices `Mⱼ·Bⱼ⁻¹` of every bone of every chain at time `t` (no allocation).
fn skin_matrices(t: f32) -> [[Affine3A; BONES]; CHAINS] {
    let mut out = [[Affine3A::IDENTITY; BONES]; CHAINS];
    for (c, chain) in out.iter_mut().enumerate() {
        let mut m = chain_root(c);
        for (j, s) in chain.iter_mut().enumerate() {
            if j > 0 {
                m *= Affine3A::from_translation(Vec3::new(0.0, BONE_LEN, 0.0));
            }
            // Alternate the bending axis between local z and x: the chain bends and twists.
            let axis = if j.is_multiple_of(2) {
                Vec3::Z
            } else {
                Vec3::X
            };
            m *= Affine3A::from_axis_angle(axis, joint_angle(c, j, t));
            let rest_inv = Affine3A::from_translation(Vec3::new(0.0, -(j as f32) * BONE_LEN, 0.0));
            *s = m * rest_inv;
        }
    }
    out
}

impl Animation for Twister {
    fn vertex_count(&self) -> usize {
        self.verts.len()
    }
    fn evaluate(&self, t: f32, out: &mut [Vec3A]) {
        let m = skin_matrices(t);
        for (o, v) in out.iter_mut().zip(&self.verts) {
            let ms = &m[v.chain as usize];
            let a = ms[v.b0 as usize].transform_point3a(v.rest);
            *o = if v.w0 >= 1.0 {
                a
            } else {
                let b = ms[v.b1 as usize].transform_point3a(v.rest);
                a * v.w0 + b * (1.0 - v.w0)
            };
        }
    }
    fn motion(&self) -> MotionKind {
        MotionKind::Deforming
    }
}

/// Bone pair and weight of a point at height `h` along a chain.
fn weights(h: f32) -> (u8, u8, f32) {
    let x = (h / BONE_LEN).clamp(0.0, BONES as f32 - 1e-4);
    let b = x.floor() as usize;
    let f = x - b as f32;
    if f > 1.0 - BLEND && b + 1 < BONES {
        // Approaching joint b+1 from below.
        let s = (f - (1.0 - BLEND)) / (2.0 * BLEND);
        (b as u8, b as u8 + 1, 1.0 - s)
    } else if f < BLEND && b > 0 {
        let s = (f + BLEND) / (2.0 * BLEND);
        (b as u8 - 1, b as u8, 1.0 - s)
    } else {
        (b as u8, b as u8, 1.0)
    }
}

pub(crate) fn build(triangles: usize) -> Result<Scene> {
    let per_chain = (triangles / CHAINS).max(16);
    // 2·s·rings triangles per tube (with caps): rings ≈ 2·s.
    let s = (((per_chain as f64) / 4.0).sqrt().round() as u32).max(4);
    let rings = ((per_chain as u32) / (2 * s)).max(2);
    let len = BONES as f32 * BONE_LEN;
    let mut verts = Vec::new();
    let mut tris: Vec<[u32; 3]> = Vec::new();
    for c in 0..CHAINS {
        let base = verts.len() as u32;
        // Rings of the tube from h = 0 to h = len.
        for r in 0..rings {
            let h = len * r as f32 / (rings - 1) as f32;
            let (b0, b1, w0) = weights(h);
            for k in 0..s {
                let a = std::f32::consts::TAU * k as f32 / s as f32;
                verts.push(SkinVert {
                    rest: Vec3A::new(RADIUS * a.cos(), h, RADIUS * a.sin()),
                    chain: c as u8,
                    b0,
                    b1,
                    w0,
                });
            }
        }
        let bottom = verts.len() as u32;
        verts.push(SkinVert {
            rest: Vec3A::ZERO,
            chain: c as u8,
            b0: 0,
            b1: 0,
            w0: 1.0,
        });
        let top = verts.len() as u32;
        verts.push(SkinVert {
            rest: Vec3A::new(0.0, len, 0.0),
            chain: c as u8,
            b0: BONES as u8 - 1,
            b1: BONES as u8 - 1,
            w0: 1.0,
        });
        let at = |r: u32, k: u32| base + r * s + k % s;
        for r in 0..rings - 1 {
            for k in 0..s {
                let (a, b, cc, d) = (at(r, k), at(r, k + 1), at(r + 1, k), at(r + 1, k + 1));
                tris.push([a, cc, b]);
                tris.push([b, cc, d]);
            }
        }
        for k in 0..s {
            tris.push([bottom, at(0, k), at(0, k + 1)]);
            tris.push([top, at(rings - 1, k + 1), at(rings - 1, k)]);
        }
    }
    let nt = tris.len() as u32;
    let nv = verts.len() as u32;
    Scene::new(
        "twister",
        vec![Mesh {
            name: "chains".into(),
            color: [0.85, 0.65, 0.45],
            tris: 0..nt,
            verts: 0..nv,
        }],
        tris,
        Arc::new(Twister { verts }),
        CameraTrack::Fixed(Camera {
            eye: Vec3A::new(0.0, 1.0, 1.95),
            target: Vec3A::new(0.0, 0.6, 0.0),
            up: Vec3A::Y,
            vfov_deg: 48.0,
            ortho: None,
        }),
        (0.0, 2.0),
        24.0,
    )
}
