//! Orthographic cameras: parallel rays from per-pixel origins on the camera's plane. Every exact
//! structure's hits through the renderer equal the reference's ray by ray (procedural and real
//! scenes, two frames each); the full mode's shadows use the per-pixel origins; glTF
//! `orthographic` camera nodes load and `dynray info` names the camera type.

mod common;
#[path = "loaders_common/mod.rs"]
mod loaders_common;

use common::check_image;
use dynray::procedural::Procedural;
use dynray::{Accel, AccelKind, AccelVisitor, Camera, Frame, Scene};
use dynray::{Aovs, Film, Light, Reference, RenderSettings, Renderer, Shading};
use glam::Vec3A;

/// An orthographic camera looking at `frame`'s bounds from `from`, covering `cover` of their
/// radius vertically.
fn ortho_at(frame: &Frame, from: Vec3A, cover: f32) -> Camera {
    let b = frame.bounds();
    let (c, r) = (b.center(), 0.5 * b.extent().length());
    Camera {
        eye: c + from.normalize() * 3.0 * r,
        target: c,
        up: Vec3A::Y,
        vfov_deg: 40.0,
        ortho: Some(cover * r),
    }
}

/// The orthographic camera of frame `i` (two sides).
fn camera_of(f: &Frame, i: usize) -> Camera {
    let from = [Vec3A::new(0.3, 0.5, 1.0), Vec3A::new(-1.0, 0.2, -0.4)][i % 2];
    ortho_at(f, from, 0.5)
}

/// Updates the visited structure with each frame and checks a 40×28 orthographic image of it
/// against the reference (`check_image` fails the test on any disagreement); returns the rays.
struct Check<'a> {
    frames: &'a [Frame],
}

impl AccelVisitor for Check<'_> {
    type Output = u64;
    fn visit<A: Accel + 'static>(self, mut accel: A) -> u64 {
        let mut rays = 0;
        for (i, f) in self.frames.iter().enumerate() {
            accel.update(f).expect("update");
            rays += check_image(&accel, f, &camera_of(f, i), 40, 28).rays;
        }
        rays
    }
}

fn frames(scene: &Scene) -> Vec<Frame> {
    let (t0, t1) = scene.time_range();
    [t0, 0.5 * (t0 + t1)]
        .iter()
        .map(|&t| {
            let mut f = scene.frame();
            scene.evaluate(t, &mut f);
            f
        })
        .collect()
}

/// Every exact structure, on a deforming procedural scene and on Fox (skinned), traced with
/// orthographic cameras from two sides: the same hits as the reference, ray by ray.
#[test]
fn every_exact_structure_agrees_with_the_reference_on_orthographic_rays() {
    let fox = dynray::io::load_scene(
        loaders_common::assets().join("khronos_Fox/Fox.glb"),
        &Default::default(),
    )
    .unwrap();
    for scene in [Procedural::Twister.build(900, 3).unwrap(), fox] {
        let fs = frames(&scene);
        for (i, f) in fs.iter().enumerate() {
            let rays = common::camera_rays(&camera_of(f, i), 40, 28);
            let hits = common::reference_hits(f, &rays).iter().flatten().count();
            assert!(hits > 150, "{} frame {i}: {hits} hits", scene.name());
        }
        for &k in AccelKind::ALL.iter().filter(|k| k.is_exact()) {
            let rays = k.visit(&scene, Check { frames: &fs }).unwrap();
            assert_eq!(rays, 2 * 40 * 28, "{} on {}", k.name(), scene.name());
        }
    }
}

/// The rays are parallel (the view direction) and their origins step by the pixel size on the
/// camera's plane, centred on the eye.
#[test]
fn orthographic_rays_are_parallel_from_the_camera_plane() {
    let cam = Camera::parse("eye=0,0,5,target=0,0,0,ortho=2").unwrap();
    let b = cam.basis(4, 2);
    assert!(b.ortho);
    for (x, y) in [(0, 0), (3, 1), (1, 0)] {
        assert_eq!(b.dir(x, y), Vec3A::NEG_Z);
        assert!((b.origin(x, y).z - 5.0).abs() < 1e-6);
    }
    // 4×2 pixels over 8×4 world units: pixel centres at x = −3, −1, 1, 3 and y = 1, −1.
    assert!((b.origin(0, 0) - Vec3A::new(-3.0, 1.0, 5.0)).length() < 1e-5);
    assert!((b.origin(3, 1) - Vec3A::new(3.0, -1.0, 5.0)).length() < 1e-5);
    assert!(Camera::parse("eye=0,0,5,target=0,0,0,ortho=0").is_err());
    assert!(Camera::parse("eye=0,0,5,target=0,0,0,ortho=-1").is_err());
}

/// A floor at z = 0 with a plank above it, lit straight down, seen by an oblique orthographic
/// camera: the floor is in shadow exactly where the plank is above it (`|x| < 0.5`), which the
/// full mode can only get right from each pixel's own ray origin.
#[test]
fn full_mode_shadows_use_the_per_pixel_origins() {
    let v = |x: f32, y: f32, z: f32| Vec3A::new(x, y, z);
    let p = vec![
        v(-4.0, -4.0, 0.0),
        v(4.0, -4.0, 0.0),
        v(4.0, 4.0, 0.0),
        v(-4.0, 4.0, 0.0),
        v(-0.5, -6.0, 1.0),
        v(0.5, -6.0, 1.0),
        v(0.5, 6.0, 1.0),
        v(-0.5, 6.0, 1.0),
    ];
    let tris = vec![[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]];
    let mut scene = Scene::from_triangles(p, tris).unwrap();
    let cam = Camera::parse("eye=3,0,6,target=0,0,0,ortho=3").unwrap();
    scene.set_camera(dynray::CameraTrack::Fixed(cam));
    let frame = scene.frame();
    let mut accel = Reference;
    accel.update(&frame).unwrap();
    let (w, h) = (48u32, 48u32);
    let settings = RenderSettings {
        width: w,
        height: h,
        tiles_per_thread: 3,
        aovs: Aovs {
            visibility: true,
            tri_id: true,
            depth: true,
            ..Aovs::default()
        },
    };
    let shading = Shading {
        lights: vec![Light::directional(Vec3A::NEG_Z, 1.0)],
        ..Shading::default()
    };
    let mut film = Film::default();
    let mut r = Renderer::new();
    r.render_full(&accel, &scene, &frame, &settings, &shading, &mut film)
        .unwrap();
    let basis = cam.basis(w, h);
    let (mut shadowed, mut lit) = (0, 0);
    for y in 0..h {
        for x in 0..w {
            let Some(hit) = r.hit_at(x, y) else { continue };
            if hit.tri >= 2 {
                continue;
            }
            let q = basis.origin(x, y) + basis.dir(x, y) * hit.t;
            let under = q.x.abs() < 0.5;
            if (q.x.abs() - 0.5).abs() < 0.1 {
                continue;
            }
            assert_eq!(r.visibility_at(x, y) == 0, under, "pixel ({x}, {y}) at {q}");
            if under {
                shadowed += 1;
            } else {
                lit += 1;
            }
        }
    }
    assert!(shadowed > 20 && lit > 200, "{shadowed} shadowed, {lit} lit");
}

/// A glTF `orthographic` camera node becomes the scene's camera (its `ymag` the half height,
/// looking down the node's −z), and `dynray info` says so.
#[test]
fn gltf_orthographic_cameras_load_and_info_names_them() {
    let dir = tempfile::tempdir().unwrap();
    let mut buf = Vec::new();
    for c in [-1.0f32, -1.0, 0.0, 1.0, -1.0, 0.0, 0.0, 1.0, 0.0] {
        buf.extend(c.to_le_bytes());
    }
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0,1]}}],
        "nodes":[{{"mesh":0}},{{"camera":0,"name":"top","translation":[0,0,4]}}],
        "cameras":[{{"type":"orthographic",
            "orthographic":{{"xmag":3,"ymag":2.5,"znear":0.1,"zfar":100}}}}],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}}}}]}}],
        "buffers":[{{"byteLength":36,"uri":"data:application/octet-stream;base64,{}"}}],
        "bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":36}}],
        "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"}}]}}"#,
        loaders_common::b64_encode(&buf)
    );
    let p = dir.path().join("ortho.gltf");
    std::fs::write(&p, json).unwrap();
    let l = dynray::io::load(&p, &Default::default()).unwrap();
    let cam = l.scene.camera().at(0.0);
    assert_eq!(cam.ortho, Some(2.5));
    assert!((cam.eye - Vec3A::new(0.0, 0.0, 4.0)).length() < 1e-6);
    assert!(cam.basis(8, 8).dir(3, 3).dot(Vec3A::NEG_Z) > 0.999);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_dynray"))
        .arg("info")
        .arg(&p)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(
        text.contains("camera      orthographic, half height 2.5"),
        "{text}"
    );
    assert!(text.contains("1 `top` (orthographic"), "{text}");
}
