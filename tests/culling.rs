//! Single-sided (`doubleSided: false`) and alpha-masked (`alphaMode: MASK`) materials: back
//! faces and masked-out texels are not hit, the ray goes on, and every exact structure agrees
//! with the f64 reference ray by ray through every query (`intersect`, `intersect4`,
//! `trace_tile`, `occluded`), on a hand-made scene of static and rigid meshes (shared,
//! mirrored instances) seen from both sides.

use dynray::glam::{Mat4, Vec3, Vec3A};
use dynray::verify::check_rays;
use dynray::{Accel, AccelKind, AccelVisitor, Hit, Ray, Ray4, Scene, Scratch, TileRays};
use dynray::{AlphaMode, Appearance, Filter, Image, Material, Texture, TextureRef, Wrap};
use dynray::{Frame, MotionKind};

mod common;
use common::placed::{Placed, Placement};

/// A small deterministic generator.
struct Lcg(u64);
impl Lcg {
    fn f(&mut self) -> f32 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 40) as f32) / (1u64 << 24) as f32
    }
    fn v(&mut self, s: f32) -> Vec3A {
        Vec3A::new(self.f() - 0.5, self.f() - 0.5, self.f() - 0.5) * s
    }
}

/// An 8×8 checker whose alpha is 0 or 255.
fn checker() -> Image {
    let texels = (0..64)
        .map(|i| {
            let on = (i % 8 + i / 8) % 2 == 0;
            [200, 120, 40, if on { 255 } else { 0 }]
        })
        .collect();
    Image {
        width: 8,
        height: 8,
        texels,
    }
}

/// Random quads (two triangles, uv 0..1 over each) in the unit cube, placed six times:
/// single-sided, masked (bilinear and nearest), both, and plain, static and rigid, one
/// instance mirrored.
fn scene() -> Scene {
    let mut rng = Lcg(17);
    let (mut object, mut quads, mut uv) = (Vec::new(), Vec::new(), Vec::new());
    for q in 0..12u32 {
        let c = rng.v(1.0);
        let (e1, e2) = (rng.v(1.2), rng.v(1.2));
        object.extend([c - e1 - e2, c + e1 - e2, c + e1 + e2, c - e1 + e2]);
        uv.extend([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]);
        let i = 4 * q;
        quads.push([i, i + 1, i + 2]);
        quads.push([i, i + 2, i + 3]);
    }
    let meshes: Vec<Placement> = vec![
        (MotionKind::Static, |_| Mat4::IDENTITY),
        (MotionKind::Rigid, |t| {
            Mat4::from_translation(Vec3::new(0.3, 0.1 * t, -0.4)) * Mat4::from_rotation_y(1.1 + t)
        }),
        (MotionKind::Rigid, |t| {
            Mat4::from_translation(Vec3::new(-0.2, 0.2, 0.3 * t))
                * Mat4::from_scale(Vec3::new(-1.0, 0.8, 1.3))
        }),
        (MotionKind::Static, |_| {
            Mat4::from_rotation_x(2.0) * Mat4::from_scale(Vec3::splat(0.9))
        }),
        (MotionKind::Rigid, |t| Mat4::from_rotation_z(0.5 * t + 0.3)),
        (MotionKind::Rigid, |t| {
            Mat4::from_translation(Vec3::new(0.1, -0.3, 0.0)) * Mat4::from_rotation_x(-t - 0.7)
        }),
    ];
    let n = meshes.len();
    let mut s = Placed::scene("culling", object, &quads, meshes);
    let tex = |texture| {
        Some(TextureRef {
            texture,
            tex_coord: 0,
        })
    };
    let mat = |double_sided, alpha, base_texture| Material {
        double_sided,
        alpha,
        base_texture,
        ..Material::default()
    };
    s.set_appearance(Appearance {
        materials: vec![
            mat(false, AlphaMode::Opaque, None),
            mat(true, AlphaMode::Mask(0.5), tex(0)),
            mat(false, AlphaMode::Mask(0.5), tex(1)),
            mat(false, AlphaMode::Mask(0.3), tex(0)),
        ],
        textures: vec![
            Texture {
                image: Some(0),
                wrap_s: Wrap::Repeat,
                wrap_t: Wrap::Repeat,
                filter: Filter::Bilinear,
            },
            Texture {
                image: Some(0),
                wrap_s: Wrap::Clamp,
                wrap_t: Wrap::Mirror,
                filter: Filter::Nearest,
            },
        ],
        images: vec![checker()],
        mesh_material: vec![Some(0), Some(1), Some(2), Some(3), None, Some(0)],
        uv: (0..n).flat_map(|_| uv.clone()).collect(),
        ..Appearance::default()
    })
    .expect("valid appearance");
    s
}

/// Tiles of 24×24 rays from eyes all around the scene (so every quad is seen from both sides).
fn tiles() -> Vec<(Vec3A, Vec<Vec3A>)> {
    let mut out = Vec::new();
    for k in 0..8 {
        let a = k as f32 * 0.785 + 0.2;
        let eye = Vec3A::new(3.0 * a.cos(), 1.5 * (a * 1.7).sin(), 3.0 * a.sin());
        let f = (-eye).normalize();
        let r = f.cross(Vec3A::Y).normalize();
        let u = r.cross(f);
        let dirs = (0..24 * 24)
            .map(|i| {
                let (x, y) = ((i % 24) as f32 / 23.0 - 0.5, (i / 24) as f32 / 23.0 - 0.5);
                f + r * (1.1 * x) + u * (1.1 * y)
            })
            .collect();
        out.push((eye, dirs));
    }
    out
}

/// Every query of one structure against the reference; returns the first failure.
struct Check<'a> {
    scene: &'a Scene,
    time: f32,
}

impl AccelVisitor for Check<'_> {
    type Output = Result<(), String>;
    fn visit<A: Accel + 'static>(self, mut accel: A) -> Result<(), String> {
        let mut frame = self.scene.frame();
        self.scene.evaluate(self.time, &mut frame);
        accel.update(&frame).map_err(|e| e.to_string())?;
        let name = accel.name();
        let mut s = A::Scratch::default();
        let _ = s.counters();
        for (eye, dirs) in tiles() {
            let rays: Vec<Ray> = dirs.iter().map(|&d| Ray::new(eye, d)).collect();
            let mut tile = vec![None; rays.len()];
            let tr = TileRays {
                origin: eye,
                dirs: &dirs,
                width: 24,
                t_max: f32::INFINITY,
            };
            accel.trace_tile(&frame, &tr, &mut tile, &mut s);
            let single: Vec<Option<Hit>> = rays
                .iter()
                .map(|r| accel.intersect(&frame, r, &mut s))
                .collect();
            let four: Vec<Option<Hit>> = rays
                .chunks(4)
                .flat_map(|c| accel.intersect4(&frame, &Ray4::from_slice(c), &mut s))
                .take(rays.len())
                .collect();
            for (what, hits) in [
                ("trace_tile", &tile),
                ("intersect", &single),
                ("intersect4", &four),
            ] {
                let (tally, bad) = check_rays(&frame, &rays, hits);
                if !bad.is_empty() {
                    let (i, v) = bad[0];
                    return Err(format!(
                        "{name} {what} t={}: {tally}; ray {:?} {v:?} got {:?}",
                        self.time, rays[i], hits[i]
                    ));
                }
            }
            for r in &rays {
                let want = dynray::Reference.intersect64(&frame, r).is_some();
                if accel.occluded(&frame, r, &mut s) != want {
                    return Err(format!("{name} occluded t={}: ray {r:?}", self.time));
                }
            }
        }
        Ok(())
    }
}

/// The filter changes what the reference sees, and what it sees obeys both rules.
#[test]
fn reference_culls_back_faces_and_masked_texels() {
    let scene = scene();
    let frame = scene.frame();
    let bare = Frame::from_triangles(frame.positions().to_vec(), frame.triangles().to_vec())
        .expect("valid frame");
    let (mut changed, mut masked_hits, mut total) = (0, 0, 0);
    for (eye, dirs) in tiles() {
        for &d in &dirs {
            let r = Ray::new(eye, d);
            let got = dynray::Reference.intersect64(&frame, &r).map(|h| h.hit);
            let raw = dynray::Reference.intersect64(&bare, &r).map(|h| h.hit);
            total += 1;
            if got.map(|h| h.tri) != raw.map(|h| h.tri) {
                changed += 1;
            }
            let Some(h) = got else { continue };
            let m = frame.mesh_of(h.tri);
            let [a, b, c] = frame.tri(h.tri);
            let facing = d.dot((b - a).cross(c - a)) < 0.0;
            if [0, 2, 3, 5].contains(&m) {
                assert!(
                    facing,
                    "a back face of single-sided mesh {m} was hit: {r:?}"
                );
            }
            if [1, 2, 3].contains(&m) {
                masked_hits += 1;
            }
        }
    }
    assert!(changed * 10 > total, "{changed} of {total} rays changed");
    assert!(
        masked_hits * 20 > total,
        "{masked_hits} of {total} hits on masked meshes"
    );
    // Through a masked-out texel the ray reaches what is behind: the all-hits list agrees.
    for (eye, dirs) in tiles().into_iter().take(2) {
        for &d in &dirs {
            let r = Ray::new(eye, d);
            let first = dynray::Reference.all_hits(&frame, &r).first().map(|h| h.0);
            let got = dynray::Reference.intersect64(&frame, &r).map(|h| h.hit.tri);
            assert_eq!(first, got, "{r:?}");
        }
    }
}

/// Every exact structure, every query, at two times, equals the reference.
#[test]
fn every_exact_structure_culls_like_the_reference() {
    let scene = scene();
    let mut failures = Vec::new();
    for &kind in AccelKind::ALL.iter().filter(|k| k.is_exact()) {
        for time in [0.0, 0.5] {
            let check = Check {
                scene: &scene,
                time,
            };
            match kind.visit(&scene, check) {
                Ok(Ok(())) => {}
                Ok(Err(e)) => failures.push(e),
                Err(e) => failures.push(format!("{}: {e}", kind.name())),
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
