//! Degenerate triangles are never hit, by any structure (`geom::is_degenerate`).
//!
//! Exactly collinear triangles in general position (not axis-aligned) are the hard case: the
//! f32 watertight kernel's rounded shear gives them a tiny non-zero determinant, so a structure
//! that hands them to the kernel reports hits that the f64 reference (which skips them) does
//! not. Rays are aimed at the collinear segments; every structure, through single rays, 4-ray
//! packets and the tile renderer, must agree with the reference ray by ray.

mod common;

use common::{check_image, reference_hits, tally};
use dynray::kernels::is_degenerate;
use dynray::kernels::{intersect_f32, RayPre};
use dynray::procedural::Rng;
use dynray::Ray4;
use dynray::{Aabb, Ray};
use dynray::{Accel, AccelKind, AccelVisitor, Scratch};
use dynray::{Camera, CameraTrack, Frame, Mesh, Scene, StaticPositions};
use glam::Vec3A;
use std::sync::Arc;

/// 200 exactly collinear triangles (vertices `a, a + d, a + 2d` with `d` a multiple of 1/8)
/// among 200 ordinary ones, and rays aimed at points of the collinear segments.
fn fixture() -> (Scene, Vec<Ray>) {
    let mut r = Rng::new(0xde9);
    let mut p = Vec::new();
    let mut t = Vec::new();
    let mut segments = Vec::new();
    while segments.len() < 200 {
        let a = Vec3A::new(r.range(-1.0, 1.0), r.range(-1.0, 1.0), r.range(-1.0, 1.0));
        let mut step = || r.below(7) as f32 - 3.0;
        let d = Vec3A::new(step(), step(), step()) * 0.125;
        let (b, c) = (a + d, a + d * 2.0);
        if d == Vec3A::ZERO || !is_degenerate(a, b, c) {
            continue;
        }
        let i = p.len() as u32;
        p.extend([a, b, c]);
        t.push([i, i + 1, i + 2]);
        segments.push((a, d));
    }
    for _ in 0..200 {
        let a = Vec3A::new(r.range(-1.0, 1.0), r.range(-1.0, 1.0), r.range(-1.0, 1.0));
        let i = p.len() as u32;
        p.extend([
            a,
            a + Vec3A::new(0.2, 0.0, 0.05),
            a + Vec3A::new(0.0, 0.2, -0.05),
        ]);
        t.push([i, i + 1, i + 2]);
    }
    let eye = Vec3A::new(0.3, 0.2, 4.0);
    let mut rays = Vec::new();
    let mut raw_hits = 0;
    for (k, &(a, d)) in segments.iter().enumerate() {
        for j in 0..16 {
            let target = a + d * (j as f32 / 8.0);
            // Half from the camera (the packets' common origin), half from random origins.
            let o = if j % 2 == 0 {
                eye
            } else {
                Vec3A::new(r.range(-3.0, 3.0), r.range(-3.0, 3.0), r.range(-3.0, 3.0))
            };
            let ray = Ray::new(o, target - o);
            let [v0, v1, v2] = [p[3 * k], p[3 * k + 1], p[3 * k + 2]];
            raw_hits += intersect_f32(&RayPre::new(&ray), v0, v1, v2).is_some() as usize;
            rays.push(ray);
        }
    }
    // The case is real: the raw kernel hits many of these degenerate triangles.
    assert!(
        raw_hits > 100,
        "raw kernel hits on collinear triangles: {raw_hits}"
    );
    let n = t.len() as u32;
    let nv = p.len() as u32;
    let bounds = p.iter().fold(Aabb::EMPTY, |b, &v| b.union(Aabb::new(v, v)));
    let scene = Scene::new(
        "collinear",
        vec![Mesh {
            name: "all".into(),
            color: [0.8; 3],
            tris: 0..n,
            verts: 0..nv,
        }],
        t,
        Arc::new(StaticPositions(p)),
        CameraTrack::Fixed(Camera::framing(&bounds, eye, 50.0)),
        (0.0, 1.0),
        30.0,
    )
    .expect("scene");
    (scene, rays)
}

struct Check<'a> {
    scene: &'a Scene,
    rays: &'a [Ray],
}

impl AccelVisitor for Check<'_> {
    type Output = ();
    fn visit<A: Accel + 'static>(self, mut accel: A) {
        let mut frame: Frame = self.scene.frame();
        self.scene.evaluate(0.0, &mut frame);
        accel.update(&frame).expect("update");
        let want = reference_hits(&frame, self.rays);
        let mut s = A::Scratch::default();
        let _ = s.counters();
        let single: Vec<_> = self
            .rays
            .iter()
            .map(|r| accel.intersect(&frame, r, &mut s))
            .collect();
        let mut packets = Vec::with_capacity(self.rays.len());
        for four in self.rays.chunks(4) {
            let h = accel.intersect4(&frame, &Ray4::from_slice(four), &mut s);
            packets.extend_from_slice(&h[..four.len()]);
        }
        for (what, got) in [("single", &single), ("intersect4", &packets)] {
            let t = tally(&frame, self.rays, got, &want);
            assert_eq!(t.disagreements(), 0, "{} {what}: {t}", accel.name());
        }
        let cam = self.scene.camera().at(0.0);
        let t = check_image(&accel, &frame, &cam, 96, 96);
        assert_eq!(t.disagreements(), 0, "{} tiles: {t}", accel.name());
    }
}

#[test]
fn no_structure_hits_a_degenerate_triangle() {
    let (scene, rays) = fixture();
    for &kind in AccelKind::ALL {
        // Embree's ROBUST mode hits collinear triangles (97 false hits and 20 leaks in these
        // 3200 rays): a measured row of the report (`embree-robust-*`), not a structure of ours.
        if kind.name().starts_with("embree-robust") {
            continue;
        }
        kind.visit(
            &scene,
            Check {
                scene: &scene,
                rays: &rays,
            },
        )
        .expect("build");
    }
}
