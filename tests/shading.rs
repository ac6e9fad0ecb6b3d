//! The full shading mode: hard shadows agree with the f64 reference ray by ray for every
//! structure, a convex surface never shadows itself (the exact offset rule), shadows fall where
//! an occluder stands, and the renderer's buffers stop growing.

mod common;

use dynray::kernels::geometric_normal;
use dynray::procedural::Procedural;
use dynray::Ray;
use dynray::{Accel, AccelKind, AccelVisitor, Reference};
use dynray::{Aovs, Film, Light, RenderSettings, Renderer, Shading, SHADOW_SLACK};
use dynray::{Camera, CameraTrack, Frame, Mesh, Scene, StaticPositions};
use glam::Vec3A;
use std::sync::Arc;

fn settings(n: u32) -> RenderSettings {
    RenderSettings {
        width: n,
        height: n,
        tiles_per_thread: 4,
        aovs: Aovs {
            visibility: true,
            ..Aovs::default()
        },
    }
}

/// The visibility bit the reference gives pixel `(x, y)` for `light` (the rule of
/// `render::shaded`: the closest hit from the light towards the point is its own triangle, none,
/// or within the slack of the point).
fn reference_lit(
    frame: &Frame,
    cam: &Camera,
    n: u32,
    x: u32,
    y: u32,
    hit: dynray::Hit,
    light: &Light,
) -> bool {
    let b = cam.basis(n, n);
    let d = b.dir(x, y);
    let p = b.eye + d * hit.t;
    let [v0, v1, v2] = frame.tri(hit.tri);
    let mut ng = geometric_normal(v0, v1, v2);
    if ng.dot(d) > 0.0 {
        ng = -ng;
    }
    let (origin, dir) = match *light {
        Light::Point { position, .. } => (position, p - position),
        _ => unreachable!("the tests use point lights"),
    };
    if ng.dot((origin - p).normalize_or_zero()) <= 0.0 {
        return false;
    }
    let ray = Ray::new(origin, dir).with_range(0.0, 1.0 + SHADOW_SLACK);
    match Reference.intersect64(frame, &ray) {
        None => true,
        Some(r) => r.hit.tri == hit.tri || r.hit.t >= 1.0 - SHADOW_SLACK,
    }
}

struct CheckShadows<'a> {
    scene: &'a Scene,
    frame: &'a Frame,
    n: u32,
}

impl AccelVisitor for CheckShadows<'_> {
    type Output = (usize, usize);
    fn visit<A: Accel + 'static>(self, mut accel: A) -> (usize, usize) {
        accel.update(self.frame).unwrap();
        let mut r = Renderer::<A>::new();
        let mut film = Film::default();
        let shading = Shading::default();
        r.render_full(
            &accel,
            self.scene,
            self.frame,
            &settings(self.n),
            &shading,
            &mut film,
        )
        .unwrap();
        let cam = self.scene.camera().at(self.frame.time());
        let light = Light::key_light(&cam);
        let (mut lit, mut dark) = (0, 0);
        for y in 0..self.n {
            for x in 0..self.n {
                let Some(h) = r.hit_at(x, y) else {
                    assert_eq!(r.visibility_at(x, y), 0);
                    continue;
                };
                let want = reference_lit(self.frame, &cam, self.n, x, y, h, &light);
                let got = r.visibility_at(x, y) & 1 == 1;
                assert_eq!(got, want, "{}: pixel ({x}, {y}) hit {h:?}", accel.name());
                if want {
                    lit += 1
                } else {
                    dark += 1
                }
            }
        }
        (lit, dark)
    }
}

/// Every structure's shadow tiles give the reference's visibility on every pixel, on a real
/// mixed scene (its own camera) and a procedural one; both have lit and shadowed pixels.
#[test]
fn shadows_agree_with_the_reference_for_every_structure() {
    let stage = dynray::io::load_scene(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../shared/assets/khronos_CesiumMilkTruck/CesiumMilkTruck.glb"),
        &Default::default(),
    )
    .unwrap();
    let twister = Procedural::Twister.build(4_000, 2).unwrap();
    for scene in [&stage, &twister] {
        let frame = scene.frame();
        for &kind in AccelKind::ALL {
            if matches!(kind, AccelKind::Reference | AccelKind::BruteMt) {
                continue;
            }
            let (lit, dark) = kind
                .visit(
                    scene,
                    CheckShadows {
                        scene,
                        frame: &frame,
                        n: 40,
                    },
                )
                .unwrap();
            assert!(
                lit > 20 && dark > 20,
                "{}: {lit} lit, {dark} dark",
                kind.name()
            );
        }
    }
}

/// A closed convex mesh (a subdivided octahedron pushed onto a sphere) lit from outside: every
/// visible point that faces the light is lit. A shadow ray that started on the surface with a
/// bad offset would hit its own or a neighbouring triangle (acne).
#[test]
fn convex_surfaces_do_not_shadow_themselves() {
    let (pos, tris) = sphere(4);
    let cam = Camera {
        eye: Vec3A::new(0.3, 0.4, 3.0),
        target: Vec3A::ZERO,
        up: Vec3A::Y,
        vfov_deg: 45.0,
        ortho: None,
    };
    let scene = static_scene(pos, tris, cam);
    let frame = scene.frame();
    let mut g = dynray::Grid::cgt(16).unwrap();
    g.update(&frame).unwrap();
    let mut r = Renderer::new();
    let mut film = Film::default();
    r.render_full(
        &g,
        &scene,
        &frame,
        &settings(64),
        &Shading::default(),
        &mut film,
    )
    .unwrap();
    let light = Light::key_light(&cam);
    let Light::Point { position, .. } = light else {
        unreachable!()
    };
    let b = cam.basis(64, 64);
    let mut facing = 0;
    for y in 0..64 {
        for x in 0..64 {
            let Some(h) = r.hit_at(x, y) else { continue };
            let p = b.eye + b.dir(x, y) * h.t;
            let [a, bb, c] = frame.tri(h.tri);
            let mut ng = geometric_normal(a, bb, c);
            if ng.dot(b.dir(x, y)) > 0.0 {
                ng = -ng;
            }
            if ng.dot((position - p).normalize()) > 1e-3 {
                facing += 1;
                assert_eq!(r.visibility_at(x, y), 1, "acne at ({x}, {y})");
            }
        }
    }
    assert!(facing > 500, "{facing}");
}

/// A unit sphere of `8·4^level` triangles.
fn sphere(level: u32) -> (Vec<Vec3A>, Vec<[u32; 3]>) {
    let mut pos = vec![
        Vec3A::X,
        Vec3A::NEG_X,
        Vec3A::Y,
        Vec3A::NEG_Y,
        Vec3A::Z,
        Vec3A::NEG_Z,
    ];
    let mut tris: Vec<[u32; 3]> = vec![
        [0, 2, 4],
        [2, 1, 4],
        [1, 3, 4],
        [3, 0, 4],
        [2, 0, 5],
        [1, 2, 5],
        [3, 1, 5],
        [0, 3, 5],
    ];
    for _ in 0..level {
        let mut mid = std::collections::HashMap::new();
        let mut m = |a: u32, b: u32, pos: &mut Vec<Vec3A>| -> u32 {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                pos.push(((pos[a as usize] + pos[b as usize]) * 0.5).normalize());
                pos.len() as u32 - 1
            })
        };
        let mut next = Vec::new();
        for [a, b, c] in tris {
            let (ab, bc, ca) = (m(a, b, &mut pos), m(b, c, &mut pos), m(c, a, &mut pos));
            next.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
        }
        tris = next;
    }
    (pos, tris)
}

fn static_scene(pos: Vec<Vec3A>, tris: Vec<[u32; 3]>, cam: Camera) -> Scene {
    let meshes = vec![Mesh {
        name: "m".into(),
        color: [0.8; 3],
        tris: 0..tris.len() as u32,
        verts: 0..pos.len() as u32,
    }];
    Scene::new(
        "test",
        meshes,
        tris,
        Arc::new(StaticPositions(pos)),
        CameraTrack::Fixed(cam),
        (0.0, 0.0),
        30.0,
    )
    .unwrap()
}

/// A box floating over a ground plane, lit from straight above: the ground under the box is in
/// shadow, the ground far from it is lit.
#[test]
fn an_occluder_casts_its_shadow() {
    let mut pos = vec![
        Vec3A::new(-4.0, 0.0, -4.0),
        Vec3A::new(4.0, 0.0, -4.0),
        Vec3A::new(4.0, 0.0, 4.0),
        Vec3A::new(-4.0, 0.0, 4.0),
    ];
    let mut tris = vec![[0, 1, 2], [0, 2, 3]];
    // A square plate at y = 1 over x, z in [-1, 1].
    pos.extend([
        Vec3A::new(-1.0, 1.0, -1.0),
        Vec3A::new(1.0, 1.0, -1.0),
        Vec3A::new(1.0, 1.0, 1.0),
        Vec3A::new(-1.0, 1.0, 1.0),
    ]);
    tris.extend([[4, 5, 6], [4, 6, 7]]);
    // Low enough to see the ground under the plate: the ray to the origin passes z = 1 at
    // y = 3/8, below the plate.
    let cam = Camera {
        eye: Vec3A::new(0.0, 3.0, 8.0),
        target: Vec3A::ZERO,
        up: Vec3A::Y,
        vfov_deg: 60.0,
        ortho: None,
    };
    let scene = static_scene(pos, tris, cam);
    let frame = scene.frame();
    let mut g = dynray::Grid::cgt(16).unwrap();
    g.update(&frame).unwrap();
    for light in [
        Light::point(Vec3A::new(0.0, 20.0, 0.0), 1.0),
        Light::directional(Vec3A::new(0.0, -1.0, 0.0), 1.0),
    ] {
        occluder_shadow(&scene, &frame, &g, &cam, light);
    }
}

fn occluder_shadow(scene: &Scene, frame: &Frame, g: &dynray::Grid, cam: &Camera, light: Light) {
    let shading = Shading {
        lights: vec![light],
        ..Shading::default()
    };
    let mut r = Renderer::new();
    let mut film = Film::default();
    r.render_full(g, scene, frame, &settings(64), &shading, &mut film)
        .unwrap();
    let b = cam.basis(64, 64);
    let (mut shadowed_under, mut lit_far) = (0, 0);
    for y in 0..64 {
        for x in 0..64 {
            let Some(h) = r.hit_at(x, y) else { continue };
            if h.tri >= 2 {
                // The plate's underside faces away from the light: dark without a shadow ray.
                continue;
            }
            let p = b.eye + b.dir(x, y) * h.t;
            let v = r.visibility_at(x, y);
            if p.x.abs() < 0.9 && p.z.abs() < 0.9 {
                assert_eq!(v, 0, "ground at {p} under the plate should be in shadow");
                shadowed_under += 1;
            } else if p.x.abs() > 1.5 || p.z.abs() > 1.5 {
                assert_eq!(v, 1, "ground at {p} should be lit");
                lit_far += 1;
            }
        }
    }
    assert!(
        lit_far > 100 && shadowed_under > 20,
        "{lit_far} lit, {shadowed_under} shadowed"
    );
}

/// Embree's shadow rays go through its occlusion query: `rtcOccluded16` over the 4×4 blocks of
/// a shadow tile gives, ray by ray, the answer of `rtcOccluded1` and of a closest-hit query on
/// the same range, on every light-facing camera hit of CesiumMilkTruck and of a procedural scene
/// (both with lit and shadowed points); the one-ray rows answer by `rtcOccluded1`.
#[cfg(feature = "embree")]
#[test]
fn embree_occlusion_tiles_agree_with_its_single_rays() {
    use dynray::{EmbreeAccel, EmbreeBuild, EmbreePacket, TileRays};
    let truck = dynray::io::load_scene(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../shared/assets/khronos_CesiumMilkTruck/CesiumMilkTruck.glb"),
        &Default::default(),
    )
    .unwrap();
    let twister = Procedural::Twister.build(4_000, 2).unwrap();
    for scene in [&truck, &twister] {
        let frame = scene.frame();
        let mut bvh = dynray::BvhAccel::new(dynray::BvhMode::Refit);
        bvh.update(&frame).unwrap();
        let cam = scene.camera().at(frame.time());
        let mut r = Renderer::new();
        r.trace(&bvh, &frame, &cam, &settings(48)).unwrap();
        let Light::Point { position, .. } = Light::key_light(&cam) else {
            unreachable!()
        };
        let b = cam.basis(48, 48);
        let dirs: Vec<Vec3A> = (0..48 * 48)
            .filter_map(|i| {
                let (x, y) = (i % 48, i / 48);
                let h = r.hit_at(x, y)?;
                let p = b.eye + b.dir(x, y) * h.t;
                Some(p - position)
            })
            .collect();
        let dirs = &dirs[..dirs.len() / 16 * 16];
        let tile = TileRays {
            origin: position,
            dirs,
            width: 16,
            t_max: 1.0 - SHADOW_SLACK,
        };
        for packet in [EmbreePacket::Packet16, EmbreePacket::Single] {
            let mut e = EmbreeAccel::new(EmbreeBuild::Refit, packet);
            e.update(&frame).unwrap();
            assert!(e.occlusion_shadows());
            let mut s = Default::default();
            let mut got = vec![false; dirs.len()];
            e.occluded_tile(&frame, &tile, &mut got, &mut s);
            let mut shadowed = 0;
            for (i, &g) in got.iter().enumerate() {
                let ray = tile.ray(i);
                assert_eq!(g, e.occluded(&frame, &ray, &mut s), "{packet:?} ray {i}");
                assert_eq!(
                    g,
                    e.intersect(&frame, &ray, &mut s).is_some(),
                    "{packet:?} ray {i}"
                );
                shadowed += usize::from(g);
            }
            assert!(
                shadowed > 10 && got.len() - shadowed > 10,
                "{shadowed} of {} shadowed",
                got.len()
            );
        }
    }
}
