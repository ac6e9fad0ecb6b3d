//! Foundation: the f32 watertight brute force agrees with the f64 reference on every procedural
//! scene; tile rendering is deterministic across threads and tile counts; scenes validate input.

mod common;

use common::{camera_rays, check_image, trace_single};
use dynray::procedural::Procedural;
use dynray::verify::Tally;
use dynray::{render_frame, Aovs, Film, RenderSettings, Renderer};
use dynray::{Accel, BruteF32, Reference};
use dynray::{Keyframes, MotionKind};
use glam::Vec3A;

#[test]
fn brute_f32_agrees_with_reference_on_every_procedural_scene() {
    for p in Procedural::ALL {
        let scene = p.build(1_500, 3).unwrap();
        let mut frame = scene.frame();
        let mut total = Tally::default();
        for f in [0u32, 10, 20, 30, 47] {
            scene.evaluate(scene.frame_time(f), &mut frame);
            let cam = scene.camera().at(frame.time());
            let t = check_image(&BruteF32::default(), &frame, &cam, 64, 64);
            total.merge(&t);
        }
        println!("{}: {total}", p.name());
        assert!(
            total.agree + total.ties > total.rays / 5,
            "{}: too few hits",
            p.name()
        );
        // Edge ambiguities are f32 rounding at edges: allowed, but rare.
        assert!(
            total.edge_ambiguous * 1000 <= total.rays,
            "{}: {total}",
            p.name()
        );
    }
}

#[test]
fn brute_f32_agrees_at_larger_size_on_default_scene() {
    let scene = dynray::procedural::default_scene().unwrap();
    let mut frame = scene.frame();
    scene.evaluate(0.75, &mut frame);
    // Sample rays of a 256² image (every 7th pixel) to stay quick.
    let cam = scene.camera().at(0.75);
    let rays: Vec<_> = camera_rays(&cam, 256, 256).into_iter().step_by(7).collect();
    let hits = trace_single(&BruteF32::default(), &frame, &rays);
    let (tally, bad) = dynray::verify::check_rays(&frame, &rays, &hits);
    println!("default scene: {tally}");
    assert!(bad.is_empty(), "{tally}");
    assert!(tally.agree > 1000);
}

fn film(threads: usize, k: u32) -> Film {
    let scene = Procedural::Marbles.build(3_000, 9).unwrap();
    let settings = RenderSettings {
        width: 80,
        height: 56,
        tiles_per_thread: k,
        aovs: Aovs::ALL,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| render_frame(&mut BruteF32::default(), &scene, 0.6, &settings).unwrap())
}

#[test]
fn film_is_bit_identical_for_threads_and_tile_counts() {
    let a = film(1, 1);
    for (t, k) in [(2, 1), (2, 10), (1, 37), (2, 100), (3, 7)] {
        let b = film(t, k);
        assert!(a == b, "film differs for {t} threads, k = {k}");
    }
    // The film is not trivially empty.
    let hits = a
        .tri_id
        .as_ref()
        .unwrap()
        .iter()
        .filter(|&&i| i != u32::MAX)
        .count();
    assert!(hits > 500, "{hits} hits");
    let z = a.depth.as_ref().unwrap();
    assert!(z.iter().any(|z| z.is_finite()) && z.iter().any(|z| z.is_infinite()));
}

#[test]
fn renderer_reuses_buffers_after_the_second_frame() {
    let scene = Procedural::Wave.build(2_000, 1).unwrap();
    let settings = RenderSettings {
        width: 48,
        height: 40,
        tiles_per_thread: 4,
        aovs: Aovs::ALL,
    };
    let accel = BruteF32::default();
    let mut r = Renderer::<BruteF32>::new();
    let mut film = Film::default();
    let mut frame = scene.frame();
    let mut caps = Vec::new();
    for f in 0..5 {
        scene.evaluate(scene.frame_time(f), &mut frame);
        r.render(&accel, &scene, &frame, &settings, &mut film)
            .unwrap();
        caps.push((
            frame.positions().as_ptr() as usize,
            film.color.as_ref().unwrap().capacity(),
            r.memory_bytes(),
        ));
    }
    assert!(caps[0].2 > 0, "the renderer holds no buffer: {caps:?}");
    assert!(caps[2..].iter().all(|c| *c == caps[2]), "{caps:?}");
}

#[test]
fn reference_tie_rule_picks_the_smaller_triangle_index() {
    // Two coincident triangles: both hit at the same t.
    let p = vec![
        Vec3A::new(-1.0, -1.0, 0.0),
        Vec3A::new(1.0, -1.0, 0.0),
        Vec3A::new(0.0, 1.0, 0.0),
    ];
    let frame = dynray::Frame::from_triangles(p, vec![[0, 1, 2], [0, 1, 2], [2, 1, 0]]).unwrap();
    let ray = dynray::Ray::new(Vec3A::new(0.0, 0.0, 5.0), Vec3A::new(0.0, 0.0, -1.0));
    let r = Reference.intersect64(&frame, &ray).unwrap();
    assert_eq!(r.hit.tri, 0);
    let b = trace_single(&BruteF32::default(), &frame, &[ray])[0].unwrap();
    assert_eq!(b.tri, 0);
    assert_eq!(Reference.all_hits(&frame, &ray).len(), 3);
}

#[test]
fn procedural_scenes_are_deterministic_and_sized() {
    for p in Procedural::ALL {
        for n in [1_000usize, 20_000] {
            let a = p.build(n, 5).unwrap();
            let tris = a.triangle_count();
            assert!(
                (tris as f64) > n as f64 * 0.8 && (tris as f64) < n as f64 * 1.25,
                "{}: asked {n}, got {tris}",
                p.name()
            );
            let b = p.build(n, 5).unwrap();
            let (mut fa, mut fb) = (a.frame(), b.frame());
            a.evaluate(1.3, &mut fa);
            b.evaluate(1.3, &mut fb);
            assert_eq!(fa.positions(), fb.positions());
            assert!(fa.positions().iter().all(|v| v.is_finite()));
            // The scene moves.
            let mut f0 = a.frame();
            a.evaluate(0.0, &mut f0);
            assert_ne!(f0.positions(), fa.positions(), "{} does not move", p.name());
        }
    }
    assert!(Procedural::Wave.build(10, 1).is_err());
    assert_eq!(Procedural::from_name("marbles"), Some(Procedural::Marbles));
}

#[test]
fn million_triangle_scene_builds() {
    let s = Procedural::Wave.build(1_000_000, 1).unwrap();
    assert!(s.triangle_count() >= 990_000);
}

#[test]
fn keyframes_validate_and_interpolate() {
    let a = vec![Vec3A::ZERO, Vec3A::X];
    let b = vec![Vec3A::Y, Vec3A::X * 3.0];
    let k = Keyframes::new(vec![0.0, 2.0], vec![a.clone(), b], MotionKind::Deforming).unwrap();
    let mut out = vec![Vec3A::ZERO; 2];
    use dynray::Animation;
    k.evaluate(1.0, &mut out);
    assert_eq!(out, vec![Vec3A::Y * 0.5, Vec3A::X * 2.0]);
    k.evaluate(-5.0, &mut out);
    assert_eq!(out, a);
    k.evaluate(f32::NAN, &mut out);
    assert_eq!(out, a);
    assert!(Keyframes::new(
        vec![0.0, 0.0],
        vec![a.clone(), a.clone()],
        MotionKind::Rigid
    )
    .is_err());
    assert!(Keyframes::new(
        vec![0.0, 1.0],
        vec![a.clone(), vec![Vec3A::ZERO]],
        MotionKind::Rigid
    )
    .is_err());
    assert!(Keyframes::new(vec![], vec![], MotionKind::Rigid).is_err());
}

#[test]
fn scene_rejects_bad_indices_and_ranges() {
    use dynray::{Camera, CameraTrack, Mesh, Scene, StaticPositions};
    use std::sync::Arc;
    let cam = CameraTrack::Fixed(Camera {
        eye: Vec3A::Z,
        target: Vec3A::ZERO,
        up: Vec3A::Y,
        vfov_deg: 45.0,
        ortho: None,
    });
    let anim = Arc::new(StaticPositions(vec![Vec3A::ZERO; 3]));
    let mesh = |n: u32| Mesh {
        name: "m".into(),
        color: [1.0; 3],
        tris: 0..n,
        verts: 0..3,
    };
    let ok = Scene::new(
        "s",
        vec![mesh(1)],
        vec![[0, 1, 2]],
        anim.clone(),
        cam.clone(),
        (0.0, 1.0),
        24.0,
    );
    assert!(ok.is_ok());
    let e = Scene::new(
        "s",
        vec![mesh(1)],
        vec![[0, 1, 3]],
        anim.clone(),
        cam.clone(),
        (0.0, 1.0),
        24.0,
    );
    assert!(e.unwrap_err().to_string().contains("index"));
    assert!(Scene::new(
        "s",
        vec![mesh(2)],
        vec![[0, 1, 2]],
        anim.clone(),
        cam.clone(),
        (0.0, 1.0),
        24.0
    )
    .is_err());
    assert!(Scene::new(
        "s",
        vec![mesh(1)],
        vec![[0, 1, 2]],
        anim.clone(),
        cam.clone(),
        (1.0, 0.0),
        24.0
    )
    .is_err());
    assert!(Scene::new(
        "s",
        vec![mesh(1)],
        vec![[0, 1, 2]],
        anim,
        cam,
        (0.0, 1.0),
        0.0
    )
    .is_err());
}

#[test]
fn render_settings_are_validated() {
    let scene = Procedural::Wave.build(200, 1).unwrap();
    let mut s = RenderSettings {
        width: 0,
        height: 8,
        tiles_per_thread: 4,
        aovs: Aovs::default(),
    };
    assert!(render_frame(&mut BruteF32::default(), &scene, 0.0, &s).is_err());
    s.width = 8;
    s.tiles_per_thread = 0;
    assert!(render_frame(&mut BruteF32::default(), &scene, 0.0, &s).is_err());
    assert!(Aovs::parse("color,bogus").is_err());
    assert!(Aovs::parse("").is_err());
    assert_eq!(Aovs::parse("all").unwrap(), Aovs::ALL);
}

#[test]
fn reference_is_an_accel() {
    let scene = Procedural::Explode.build(400, 2).unwrap();
    let mut frame = scene.frame();
    scene.evaluate(0.9, &mut frame);
    let mut r = Reference;
    r.update(&frame).unwrap();
    let cam = scene.camera().at(0.9);
    let t = check_image(&r, &frame, &cam, 24, 24);
    assert_eq!(t.agree + t.ties, t.rays);
}
