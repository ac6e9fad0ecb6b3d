//! The baselines (obvhs; Embree with `--features embree`) agree ray by ray with the f64 reference
//! on the procedural scenes, over several frames of the animation.

mod common;

use common::scene_rays;
use dynray::procedural::Procedural;
use dynray::verify::{compare, Tally};
use dynray::{Accel, ObvhsBvh, ObvhsMode, Reference};
use dynray::{Frame, Scene};
use dynray::{Hit, Ray};
use dynray::{RenderSettings, Renderer};

const SIZE: u32 = 64;
const TRIS: usize = 4000;

fn reference_hits(frame: &Frame, rays: &[Ray]) -> Vec<Option<Hit>> {
    use rayon::prelude::*;
    rays.par_iter()
        .map(|r| Reference.intersect64(frame, r).map(|h| h.hit))
        .collect()
}

/// Traces every frame of `frames` of `scene` through `accel` (updated each frame, in order) with
/// the tile renderer and with single rays, and tallies both against the reference.
fn check_structure<A: Accel>(accel: &mut A, scene: &Scene, frames: &[u32]) -> Tally {
    let settings = RenderSettings {
        width: SIZE,
        height: SIZE,
        tiles_per_thread: 4,
        aovs: Default::default(),
    };
    let mut renderer = Renderer::new();
    let mut tally = Tally::default();
    let mut frame = scene.frame();
    for &f in frames {
        scene.evaluate(scene.frame_time(f), &mut frame);
        accel.update(&frame).expect("update");
        let camera = scene.camera().at(frame.time());
        renderer
            .trace(accel, &frame, &camera, &settings)
            .expect("trace");
        let tiles = renderer.hits_row_major();
        let rays = scene_rays(scene, frame.time(), SIZE, SIZE);
        let want = reference_hits(&frame, &rays);
        let mut s = A::Scratch::default();
        for (i, r) in rays.iter().enumerate() {
            let single = accel.intersect(&frame, r, &mut s);
            assert_eq!(
                single,
                tiles[i],
                "{}: tile and single-ray hits differ at ray {i}",
                accel.name()
            );
            let (v, e) = compare(&frame, r, single.as_ref(), want[i].as_ref());
            tally.add(v, e);
        }
    }
    tally
}

fn scenes() -> Vec<(Procedural, Scene)> {
    Procedural::ALL
        .iter()
        .map(|&p| (p, p.build(TRIS, 7).expect("scene")))
        .collect()
}

#[test]
fn obvhs_agrees_with_reference_on_procedural_scenes() {
    for (p, scene) in scenes() {
        let n = scene.frame_count().max(1);
        let frames = [0, n / 3, (2 * n) / 3, n - 1];
        for mode in [ObvhsMode::Rebuild, ObvhsMode::Refit, ObvhsMode::Cwbvh] {
            let mut accel = ObvhsBvh::new(mode);
            let tally = check_structure(&mut accel, &scene, &frames);
            println!("{} {}: {tally}", p.name(), mode.name());
            assert_eq!(
                tally.disagreements(),
                0,
                "{} {}: {tally}",
                p.name(),
                mode.name()
            );
            assert!(tally.agree > tally.rays / 4, "{}: too few hits", p.name());
            assert!(
                tally.edge_ambiguous * 1000 <= tally.rays,
                "{} {}: edge-ambiguous rays are not rare: {tally}",
                p.name(),
                mode.name()
            );
        }
    }
}

#[test]
fn obvhs_handles_axis_parallel_rays_and_shared_edges() {
    // Two triangles of a unit quad sharing the diagonal; rays straight down (zero x/y direction
    // components) through the diagonal, a vertex and the interior.
    let positions = vec![
        glam::Vec3A::new(0.0, 0.0, 0.0),
        glam::Vec3A::new(1.0, 0.0, 0.0),
        glam::Vec3A::new(1.0, 1.0, 0.0),
        glam::Vec3A::new(0.0, 1.0, 0.0),
        // A degenerate (collinear) triangle above the quad, on the rays' path: never hit.
        glam::Vec3A::new(0.0, 0.0, 1.0),
        glam::Vec3A::new(1.0, 1.0, 1.0),
        glam::Vec3A::new(0.5, 0.5, 1.0),
    ];
    let frame = Frame::from_triangles(positions, vec![[0, 1, 2], [0, 2, 3], [4, 5, 6]]).unwrap();
    for mode in [ObvhsMode::Rebuild, ObvhsMode::Refit, ObvhsMode::Cwbvh] {
        let mut accel = ObvhsBvh::new(mode);
        accel.update(&frame).expect("update");
        let mut s = Default::default();
        let mut tally = Tally::default();
        for &(x, y) in &[
            (0.5, 0.5),
            (0.25, 0.25),
            (1.0, 1.0),
            (0.0, 0.0),
            (0.75, 0.25),
            (0.25, 0.75),
            (1.0, 0.5),
            (1.5, 0.5),
        ] {
            let r = Ray::new(
                glam::Vec3A::new(x, y, 2.0),
                glam::Vec3A::new(0.0, 0.0, -1.0),
            );
            let got = accel.intersect(&frame, &r, &mut s);
            let want = Reference.intersect64(&frame, &r).map(|h| h.hit);
            assert_eq!(
                got.map(|h| h.tri),
                want.map(|h| h.tri),
                "{mode:?} at {x},{y}"
            );
            let (v, e) = compare(&frame, &r, got.as_ref(), want.as_ref());
            tally.add(v, e);
        }
        assert_eq!(tally.disagreements(), 0, "{mode:?}: {tally}");
    }
}

#[test]
fn obvhs_refit_follows_the_animation_and_reuses_buffers() {
    let scene = Procedural::Explode.build(2000, 3).expect("scene");
    let mut frame = scene.frame();
    let mut accel = ObvhsBvh::new(ObvhsMode::Refit);
    let mut nodes = Vec::new();
    for f in 0..4 {
        scene.evaluate(scene.frame_time(f * 5), &mut frame);
        nodes.push(accel.update(&frame).expect("update").nodes);
    }
    // Refit keeps the topology of the first frame.
    assert!(nodes.windows(2).all(|w| w[0] == w[1]), "{nodes:?}");
    let rays = scene_rays(&scene, frame.time(), SIZE, SIZE);
    let want = reference_hits(&frame, &rays);
    let mut s = Default::default();
    let mut tally = Tally::default();
    for (r, w) in rays.iter().zip(&want) {
        let got = accel.intersect(&frame, r, &mut s);
        let (v, e) = compare(&frame, r, got.as_ref(), w.as_ref());
        tally.add(v, e);
    }
    assert_eq!(tally.disagreements(), 0, "{tally}");
}

#[cfg(feature = "embree")]
mod embree {
    use super::*;
    use dynray::{EmbreeAccel, EmbreeBuild, EmbreePacket};

    #[test]
    fn embree_agrees_with_reference_up_to_edge_ambiguity() {
        for (p, scene) in scenes() {
            let n = scene.frame_count().max(1);
            let frames = [0, n / 2, n - 1];
            for build in [EmbreeBuild::Low, EmbreeBuild::Refit] {
                for packet in [EmbreePacket::Single, EmbreePacket::Packet16] {
                    let mut accel = EmbreeAccel::new(build, packet);
                    let tally = check_structure(&mut accel, &scene, &frames);
                    println!("{} {}: {tally}", p.name(), accel.name());
                    // Embree's f32 test is not watertight in our sense: rays through shared
                    // edges may flip or slip through, and these are counted as edge-ambiguous.
                    // Anything else would be a bug in the adapter.
                    assert_eq!(
                        tally.disagreements(),
                        0,
                        "{} {}: {tally}",
                        p.name(),
                        accel.name()
                    );
                    assert!(
                        tally.edge_ambiguous * 100 <= tally.rays,
                        "{} {}: {tally}",
                        p.name(),
                        accel.name()
                    );
                }
            }
        }
    }
}
