//! The inexact knobs of the frontier (issue #18) against the reference: each is exact where its
//! documented condition holds and shows its error where it does not.
//! * `kdtree-frustum-corners`: exact on camera tiles (regular grids of directions), a hole on a
//!   scattered tile whose interior ray leaves the corners' frustum;
//! * `bvh-lerp4` (`KeyLerp`): exact at its keys, displaced between them on a rotating scene.

mod common;

use dynray::procedural::Procedural;
use dynray::verify::{compare, Verdict};
use dynray::Frame;
use dynray::{Accel, AccelKind, BvhAccel, BvhMode, KeyLerp, Reference, TileRays};
use dynray::{KdMode, KdTreeAccel};
use glam::Vec3A;

#[test]
fn corner_ray_culling_is_exact_on_camera_tiles() {
    let scene = Procedural::Twister.build(4_000, 3).unwrap();
    let frame = scene.frame();
    let camera = scene.camera().at(frame.time());
    let mut kd = KdTreeAccel::new(KdMode::FrustumCorners);
    kd.update(&frame).unwrap();
    let t = common::check_image(&kd, &frame, &camera, 96, 64);
    assert_eq!(t.disagreements(), 0, "{t}");
    assert!(t.rays == 96 * 64 && t.agree > 0);
}

#[test]
fn corner_ray_culling_loses_an_interior_ray_outside_the_corners_frustum() {
    // Two triangles far apart (so the tree splits); a 4×4 tile whose corner rays point at the
    // empty middle, one interior ray at the right triangle.
    let p = vec![
        Vec3A::new(-6.0, -1.0, 10.0),
        Vec3A::new(-5.0, -1.0, 10.0),
        Vec3A::new(-5.5, 1.0, 10.0),
        Vec3A::new(5.0, -1.0, 10.0),
        Vec3A::new(6.0, -1.0, 10.0),
        Vec3A::new(5.5, 1.0, 10.0),
    ];
    let frame = Frame::from_triangles(p, vec![[0, 1, 2], [3, 4, 5]]).unwrap();
    let mut dirs: Vec<Vec3A> = (0..16)
        .map(|i| Vec3A::new(0.01 * (i % 4) as f32, 0.01 * (i / 4) as f32, 1.0))
        .collect();
    dirs[5] = Vec3A::new(0.55, 0.0, 1.0);
    let tile = TileRays {
        origin: Vec3A::ZERO,
        dirs: &dirs,
        width: 4,
        t_max: f32::INFINITY,
    };
    let want = Reference.intersect64(&frame, &tile.ray(5)).map(|h| h.hit);
    assert_eq!(want.map(|h| h.tri), Some(1));
    let run = |mode| {
        let mut kd = KdTreeAccel::new(mode);
        kd.update(&frame).unwrap();
        let mut out = vec![None; 16];
        kd.trace_tile(&frame, &tile, &mut out, &mut Default::default());
        out
    };
    let exact = run(KdMode::Frustum);
    assert_eq!(exact[5].map(|h| h.tri), Some(1));
    let corners = run(KdMode::FrustumCorners);
    let (v, _) = compare(&frame, &tile.ray(5), corners[5].as_ref(), want.as_ref());
    assert_eq!(v, Verdict::Hole, "{:?}", corners[5]);
    assert!(!AccelKind::KdTreeFrustumCorners.is_exact());
}

#[test]
fn key_interpolation_is_exact_at_its_keys_and_displaced_between_them() {
    let scene = Procedural::Twister.build(4_000, 5).unwrap();
    let mut lerp = KeyLerp::build(&scene, BvhAccel::new(BvhMode::Refit), 4).unwrap();
    let mut frame = scene.frame();
    let mut between = 0;
    for f in [0u32, 2, 4] {
        scene.evaluate(scene.frame_time(f), &mut frame);
        lerp.update(&frame).unwrap();
        let camera = scene.camera().at(frame.time());
        let rays = common::camera_rays(&camera, 64, 64);
        let mut s = Default::default();
        let got: Vec<_> = rays
            .iter()
            .map(|r| lerp.intersect(&frame, r, &mut s))
            .collect();
        let want = common::reference_hits(&frame, &rays);
        let bad = (0..rays.len())
            .filter(|&i| {
                compare(&frame, &rays[i], got[i].as_ref(), want[i].as_ref())
                    .0
                    .is_disagreement()
            })
            .count();
        if f % 4 == 0 {
            assert_eq!(bad, 0, "frame {f} is a key");
        } else {
            between += bad;
        }
    }
    assert!(
        between > 0,
        "the twister's rotation between keys is not linear"
    );
    assert!(!AccelKind::BvhLerpKeys.is_exact() && AccelKind::BvhLerpKeys.preprocesses());
}
