//! Motion classes per mesh instance, glTF triangle order, and the two-level scene of
//! `--accel auto` against the flat f32 brute force (the same watertight kernel, so hits must be
//! bit-identical) and the f64 reference.

mod common;
use common::placed::{Placed, Placement};

use dynray::io::{load_scene, LoadOptions};
use dynray::verify::check_rays;
use dynray::{Accel, BruteF32, Plan, TileRays, TwoLevel};
use dynray::{Frame, MotionKind, Scene};
use dynray::{Hit, Ray};
use glam::{Mat4, Vec3, Vec3A};
use std::path::PathBuf;

fn asset(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/assets")
        .join(rel)
}

fn load(rel: &str, clip: Option<&str>) -> Scene {
    let opts = LoadOptions {
        clip: clip.map(str::to_string),
        ..LoadOptions::default()
    };
    load_scene(asset(rel), &opts).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// Triangles per motion class of every shared glTF (default clip), as the file says: the
/// composites' figures are those their SOURCE.txt / INDEX.md give.
const CLASSES: &[(&str, &[(&str, usize)])] = &[
    (
        "bevy_animated_camera_and_light/animated_camera_and_light.glb",
        &[("static", 448)],
    ),
    (
        "bevy_animations_MoveThemAll/animations.gltf",
        &[("rigid", 48)],
    ),
    (
        "bevy_multiple_morph_target_meshes/multiple_morph_target_meshes.gltf",
        &[("morph", 960), ("static", 2456)],
    ),
    (
        "composite_crowd/composite_crowd.glb",
        &[
            ("static", 504),
            ("skinned", 172512),
            ("rigid", 22094),
            ("morph", 9720),
        ],
    ),
    (
        "composite_stage/composite_stage.glb",
        &[
            ("static", 79883),
            ("rigid", 8673),
            ("skinned", 43704),
            ("morph", 2430),
        ],
    ),
    ("godot_mannequiny/mannequiny.glb", &[("skinned", 13832)]),
    (
        "khronos_AnimatedMorphCube/AnimatedMorphCube.glb",
        &[("morph", 12)],
    ),
    (
        "khronos_AnimatedMorphSphere/AnimatedMorphSphere.gltf",
        &[("morph", 960)],
    ),
    (
        "khronos_AnimatedTriangle/AnimatedTriangle.gltf",
        &[("rigid", 1)],
    ),
    (
        "khronos_BoxAnimated/BoxAnimated.glb",
        &[("static", 192), ("rigid", 62)],
    ),
    ("khronos_CesiumMan/CesiumMan.glb", &[("skinned", 4672)]),
    (
        "khronos_CesiumMilkTruck/CesiumMilkTruck.glb",
        &[("static", 2088), ("rigid", 1536)],
    ),
    ("khronos_Fox/Fox.glb", &[("skinned", 576)]),
    (
        "khronos_MorphPrimitivesTest/MorphPrimitivesTest.gltf",
        &[("static", 32)],
    ),
    (
        "khronos_MorphStressTest/MorphStressTest.gltf",
        &[("morph", 2412)],
    ),
    ("khronos_RiggedFigure/RiggedFigure.glb", &[("skinned", 256)]),
    (
        "khronos_RiggedSimple/RiggedSimple.gltf",
        &[("skinned", 188)],
    ),
    ("khronos_SimpleMorph/SimpleMorph.gltf", &[("morph", 1)]),
    ("khronos_SimpleSkin/SimpleSkin.gltf", &[("skinned", 8)]),
    ("raylib_girl/girl.glb", &[("skinned", 561)]),
    ("raylib_greenman/greenman.glb", &[("skinned", 356)]),
    (
        "threejs_RobotExpressive/RobotExpressive.glb",
        &[
            ("static", 67),
            ("rigid", 1816),
            ("morph", 810),
            ("skinned", 544),
        ],
    ),
    (
        "threejs_SimpleSkinning/SimpleSkinning.gltf",
        &[("skinned", 44)],
    ),
];

/// Three times of a clip: start, an inner time off the keys, end.
fn times(scene: &Scene) -> [f32; 3] {
    let (a, b) = scene.time_range();
    [a, a + (b - a) * 0.377, b]
}

/// The loader's class per mesh equals the expected triangle counts, and each class holds what
/// it claims: static meshes keep bit-identical positions at three times, rigid (and static)
/// meshes are their object-space vertices under the reported transform, bit for bit.
#[test]
fn motion_classes_of_every_shared_gltf() {
    for (file, want) in CLASSES {
        let scene = load(file, None);
        let got: Vec<(&str, usize)> = scene
            .motion_counts()
            .iter()
            .map(|&(k, _, n)| (k.name(), n))
            .collect();
        assert_eq!(&got[..], *want, "{file}");
        let mut f0 = scene.frame();
        scene.evaluate(scene.time_range().0, &mut f0);
        let mut f = scene.frame();
        let mut mats = vec![Mat4::IDENTITY; scene.meshes().len()];
        for t in times(&scene) {
            scene.evaluate(t, &mut f);
            assert!(scene.animation().mesh_transforms(t, &mut mats), "{file}");
            for (m, mesh) in scene.meshes().iter().enumerate() {
                let v = mesh.verts.start as usize..mesh.verts.end as usize;
                let kind = scene.mesh_motion(m).kind;
                if kind == MotionKind::Static {
                    assert_eq!(
                        f.positions()[v.clone()],
                        f0.positions()[v.clone()],
                        "{file} {m}"
                    );
                }
                if let Some(obj) = scene.animation().object_positions(m) {
                    assert!(matches!(kind, MotionKind::Static | MotionKind::Rigid));
                    let placed: Vec<Vec3A> =
                        obj.iter().map(|&p| mats[m].transform_point3a(p)).collect();
                    assert_eq!(placed[..], f.positions()[v], "{file} mesh {m} t={t}");
                }
            }
        }
    }
}

/// Several nodes drawing one mesh share one shape (CesiumMilkTruck's two wheel nodes), and
/// meshes of different primitives do not.
#[test]
fn instances_of_one_mesh_share_a_shape() {
    let s = load("khronos_CesiumMilkTruck/CesiumMilkTruck.glb", None);
    let wheels: Vec<usize> = (0..s.meshes().len())
        .filter(|&m| s.meshes()[m].name.contains("Wheels"))
        .collect();
    assert_eq!(wheels.len(), 2);
    let (a, b) = (s.mesh_motion(wheels[0]), s.mesh_motion(wheels[1]));
    assert_eq!(a.shape, b.shape);
    assert_eq!(a.kind, MotionKind::Rigid);
    let shapes: std::collections::HashSet<u32> = (0..s.meshes().len())
        .map(|m| s.mesh_motion(m).shape)
        .collect();
    assert_eq!(shapes.len(), s.meshes().len() - 1);
}

/// glTF triangles are numbered in the scene traversal's order (the scene's root list in order,
/// depth first), not by node index: BoxAnimated's scene lists node 3 (outer_box) before node 0
/// (whose grandchild draws inner_box).
#[test]
fn gltf_triangles_follow_the_scene_node_order() {
    let s = load("khronos_BoxAnimated/BoxAnimated.glb", None);
    assert!(
        s.meshes()[0].name.contains("outer_box"),
        "{:?}",
        s.meshes()[0].name
    );
    assert!(
        s.meshes()[1].name.contains("inner_box"),
        "{:?}",
        s.meshes()[1].name
    );
    assert_eq!(s.meshes()[0].tris, 0..192);
}

fn camera_rays(scene: &Scene, t: f32, res: u32) -> (Vec<Ray>, dynray::CameraBasis) {
    let b = scene.camera().at(t).basis(res, res);
    (common::scene_rays(scene, t, res, res), b)
}

/// Hits of `accel` on the `res²` camera rays by tiles of `tile²` rays.
fn tiles<A: Accel>(
    a: &A,
    frame: &Frame,
    b: &dynray::CameraBasis,
    res: u32,
    tile: u32,
) -> Vec<Option<Hit>> {
    let mut out = vec![None; (res * res) as usize];
    let mut s = A::Scratch::default();
    for ty in (0..res).step_by(tile as usize) {
        for tx in (0..res).step_by(tile as usize) {
            let (w, h) = (tile.min(res - tx), tile.min(res - ty));
            let dirs: Vec<Vec3A> = (0..w * h).map(|i| b.dir(tx + i % w, ty + i / w)).collect();
            let rays = TileRays {
                origin: b.eye,
                dirs: &dirs,
                width: w,
                t_max: f32::INFINITY,
            };
            let mut hits = vec![None; dirs.len()];
            a.trace_tile(frame, &rays, &mut hits, &mut s);
            for (i, h) in hits.into_iter().enumerate() {
                out[((ty + i as u32 / w) * res + tx + i as u32 % w) as usize] = h;
            }
        }
    }
    out
}

/// The two-level scene's hits (single rays and tiles) equal the flat f32 brute force bit for
/// bit and the f64 reference, at three times of the clip, with parts forced by
/// [`Plan::split`], with the plan `auto` picks, and with the split that goes flat after its
/// first traced frame (`flat_above_rays`).
fn check_scene(scene: &Scene, res: u32, what: &str) -> usize {
    let mut checked = 0;
    let leaves = Plan {
        flat_above_rays: Some(0),
        ..Plan::split(scene)
    };
    for plan in [Plan::split(scene), Plan::for_scene(scene), leaves] {
        let mut two = TwoLevel::build(scene, &plan).unwrap();
        let mut brute = BruteF32::default();
        let mut frame = scene.frame();
        for t in times(scene) {
            scene.evaluate(t, &mut frame);
            two.update(&frame).unwrap();
            brute.update(&frame).unwrap();
            let (rays, basis) = camera_rays(scene, t, res);
            let mut s2 = Default::default();
            let mut sb = Default::default();
            let want: Vec<_> = rays
                .iter()
                .map(|r| brute.intersect(&frame, r, &mut sb))
                .collect();
            let single: Vec<_> = rays
                .iter()
                .map(|r| two.intersect(&frame, r, &mut s2))
                .collect();
            for tile in [16, 7] {
                let tiled = tiles(&two, &frame, &basis, res, tile);
                assert_eq!(tiled, want, "{what} t={t} tiles {tile}");
            }
            assert_eq!(single, want, "{what} t={t} single rays");
            let (tally, bad) = check_rays(&frame, &rays, &single);
            assert_eq!(
                tally.disagreements(),
                0,
                "{what} t={t}: {tally} {:?}",
                bad.first()
            );
            checked += want.iter().flatten().count();
        }
    }
    checked
}

/// Every shared animated glTF, every clip's first and last, three times each.
#[test]
fn two_level_hits_equal_flat_on_shared_models() {
    for (file, _) in CLASSES {
        let scene = load(file, None);
        let res = if scene.triangle_count() > 50_000 {
            16
        } else {
            32
        };
        let hits = check_scene(&scene, res, file);
        assert!(hits > 0, "{file}: no ray hit anything");
    }
    for (file, clip) in [
        ("khronos_Fox/Fox.glb", "2"),
        ("threejs_RobotExpressive/RobotExpressive.glb", "5"),
        ("khronos_MorphStressTest/MorphStressTest.gltf", "2"),
    ] {
        let scene = load(file, Some(clip));
        check_scene(&scene, 40, &format!("{file} clip {clip}"));
    }
}

/// A hand-made scene: a mirrored (negative determinant) static mesh, a non-uniformly scaled
/// rigid mesh that moves through it, and a second instance of the same shape, all sharing
/// edges with rays aimed along them.
fn placed_scene() -> Scene {
    // A 6×6 grid of quads in the unit square (shared edges and vertices).
    let k = 6u32;
    let object: Vec<Vec3A> = (0..=k)
        .flat_map(|y| {
            (0..=k).map(move |x| Vec3A::new(x as f32 / k as f32, y as f32 / k as f32, 0.0))
        })
        .collect();
    let mut quads = Vec::new();
    for y in 0..k {
        for x in 0..k {
            let i = y * (k + 1) + x;
            quads.push([i, i + 1, i + k + 2]);
            quads.push([i, i + k + 2, i + k + 1]);
        }
    }
    let meshes: Vec<Placement> = vec![
        (MotionKind::Static, |_| {
            Mat4::from_scale(Vec3::new(-2.0, 2.0, 1.0))
                * Mat4::from_translation(Vec3::new(-0.5, -0.5, 0.0))
        }),
        (MotionKind::Rigid, |t| {
            Mat4::from_translation(Vec3::new(0.0, 0.0, t - 0.5))
                * Mat4::from_rotation_y(0.3 * t)
                * Mat4::from_scale(Vec3::new(3.0, 0.37, -1.0))
        }),
        (MotionKind::Static, |_| {
            Mat4::from_translation(Vec3::new(-1.0, -1.0, 0.25))
        }),
        // Mirrored, sheared by a non-uniform scale under a rotation, far from the origin of
        // its object space.
        (MotionKind::Rigid, |t| {
            Mat4::from_translation(Vec3::new(0.2 * t, -0.4, 0.1))
                * Mat4::from_rotation_z(0.7 + t)
                * Mat4::from_scale(Vec3::new(1.3, -0.6, 2.0))
                * Mat4::from_rotation_x(0.4)
                * Mat4::from_translation(Vec3::new(-0.5, -0.5, 0.0))
        }),
        // A second rigid instance of the shape, placed to touch the first along a grid line.
        (MotionKind::Rigid, |t| {
            Mat4::from_translation(Vec3::new(-0.5, 0.5 - 0.1 * t, 0.3))
                * Mat4::from_scale(Vec3::new(0.5, -1.0, 1.0))
        }),
    ];
    Placed::scene("placed", object, &quads, meshes)
}

/// Mirrored and non-uniformly scaled instances of one shape, overlapping and sharing edges with
/// the camera's rays (the camera looks straight down the grid lines of the mirrored mesh).
#[test]
fn mirrored_and_scaled_instances_are_exact() {
    let scene = placed_scene();
    let hits = check_scene(&scene, 48, "placed");
    assert!(hits > 48 * 48, "{hits}");
}

/// Rigid meshes become instances over object-space trees, and instances of one shape share
/// one tree: the placed scene's three rigid meshes of one shape, CesiumMilkTruck's two wheels.
#[test]
fn rigid_instances_share_object_space_trees() {
    let scene = placed_scene();
    let two = TwoLevel::build(&scene, &Plan::split(&scene)).unwrap();
    assert_eq!(two.instance_counts(), (3, 1));
    let truck = load("khronos_CesiumMilkTruck/CesiumMilkTruck.glb", None);
    let plan = Plan::split(&truck);
    assert_eq!(plan.instanced_triangles(), 1536, "{}", plan.describe());
    assert_eq!(plan.moving_triangles(), 0, "{}", plan.describe());
    let two = TwoLevel::build(&truck, &plan).unwrap();
    let (instances, shapes) = two.instance_counts();
    assert!(shapes < instances, "{instances} instances, {shapes} trees");
}

/// Rays aimed at the posed vertices and edge midpoints of every mesh's triangles (the instance
/// silhouettes and their shared edges; the static meshes' shared vertices, ties at equal t in
/// the flat BVH), and one ulp to either side in each
/// direction component: the instances' hits equal the flat f32 brute force (the same kernel on
/// the same world-space vertices) bit for bit, single rays and tiles, at three times.
#[test]
fn rays_near_instance_boundaries_are_exact() {
    let scene = placed_scene();
    let mut two = TwoLevel::build(&scene, &Plan::split(&scene)).unwrap();
    let mut brute = BruteF32::default();
    let mut frame = scene.frame();
    let eye = Vec3A::new(0.3, -0.2, 4.0);
    for t in times(&scene) {
        scene.evaluate(t, &mut frame);
        two.update(&frame).unwrap();
        brute.update(&frame).unwrap();
        let mut dirs = Vec::new();
        // Every mesh, the static ones (in the flat BVH) too: a ray at a vertex shared by
        // several triangles is a tie at equal t, kept only because no box is pruned within the
        // entry pad of the closest hit (`docs/bvh.md`).
        for m in scene.meshes() {
            for tri in m.tris.clone() {
                let [a, b, c] = frame.tri(tri);
                for p in [a, b, c, (a + b) * 0.5, (b + c) * 0.5, (c + a) * 0.5] {
                    let d = p - eye;
                    dirs.push(d);
                    for k in 0..3 {
                        let mut lo = d;
                        lo[k] = lo[k].next_down();
                        let mut hi = d;
                        hi[k] = hi[k].next_up();
                        dirs.extend([lo, hi]);
                    }
                }
            }
        }
        let rays: Vec<Ray> = dirs.iter().map(|&d| Ray::new(eye, d)).collect();
        let (mut s2, mut sb) = (Default::default(), Default::default());
        let want: Vec<_> = rays
            .iter()
            .map(|r| brute.intersect(&frame, r, &mut sb))
            .collect();
        let got: Vec<_> = rays
            .iter()
            .map(|r| two.intersect(&frame, r, &mut s2))
            .collect();
        let first = |a: &[Option<Hit>]| a.iter().zip(&want).position(|(x, y)| x != y);
        if let Some(i) = first(&got) {
            panic!("t={t} ray {i} {:?}: {:?} vs {:?}", rays[i], got[i], want[i]);
        }
        let n = dirs.len() - dirs.len() % 21;
        let tile = TileRays {
            origin: eye,
            dirs: &dirs[..n],
            width: 21,
            t_max: f32::INFINITY,
        };
        let mut out = vec![None; n];
        two.trace_tile(&frame, &tile, &mut out, &mut s2);
        if let Some(i) = first(&out) {
            panic!(
                "t={t} tile ray {i} {:?}: {:?} vs {:?}",
                rays[i], out[i], want[i]
            );
        }
        assert!(want.iter().flatten().count() > rays.len() / 2);
        // No check against the f64 reference here: a ray aimed exactly at a silhouette edge
        // is where the f32 kernel and the f64 reference part (f32 misses the edge and meets the
        // surface behind; `verify` calls it a leak), for every flat structure alike; the camera
        // rays of `check_scene` are checked against the reference.
    }
}

/// The packet path of two-level tiles with invalid lanes (zero and NaN directions), a finite
/// range and tiles of odd widths (partial 4×4 chunks and 8×8 packets, a ragged last row): every
/// ray's hit equals the flat f32 brute force's with the same range, on the mirrored and scaled
/// instances of the placed scene (three instances of one shared tree) and on the milk truck
/// (two wheel instances of one tree), at three times.
#[test]
fn packet_tiles_with_invalid_lanes_and_a_range_are_exact() {
    let scenes = [
        placed_scene(),
        load("khronos_CesiumMilkTruck/CesiumMilkTruck.glb", None),
    ];
    for scene in &scenes {
        let mut two = TwoLevel::build(scene, &Plan::split(scene)).unwrap();
        let mut brute = BruteF32::default();
        let mut frame = scene.frame();
        for t in times(scene) {
            scene.evaluate(t, &mut frame);
            two.update(&frame).unwrap();
            brute.update(&frame).unwrap();
            // Odd sizes: rays run exactly down the static mirrored mesh's grid lines, through
            // vertices and edges shared by several triangles (ties at equal t, which the flat
            // BVH keeps only because no box is pruned within the entry pad of the closest hit).
            let b = scene.camera().at(t).basis(37, 29);
            for (width, t_max) in [(37u32, f32::INFINITY), (13, 4.5), (5, 1e30)] {
                let mut dirs: Vec<Vec3A> = (0..37 * 29).map(|i| b.dir(i % 37, i / 37)).collect();
                for (i, d) in dirs.iter_mut().enumerate() {
                    match i % 53 {
                        0 => *d = Vec3A::ZERO,
                        7 => *d = Vec3A::new(f32::NAN, 0.0, 1.0),
                        _ => {}
                    }
                }
                let n = dirs.len() - 3; // a ragged last row for most widths
                let tile = TileRays {
                    origin: b.eye,
                    dirs: &dirs[..n],
                    width,
                    t_max,
                };
                let mut out = vec![None; n];
                let (mut s2, mut sb) = (Default::default(), Default::default());
                two.trace_tile(&frame, &tile, &mut out, &mut s2);
                for (i, got) in out.iter().enumerate() {
                    let want = brute.intersect(&frame, &tile.ray(i), &mut sb);
                    assert_eq!(*got, want, "{} t={t} width {width} ray {i}", scene.name());
                }
                if t_max == f32::INFINITY {
                    assert!(out.iter().flatten().count() > n / 8, "{}", scene.name());
                }
            }
        }
    }
}

/// A frame that is not the scene's evaluation at its time is refused, not traced inexactly.
#[test]
fn instances_refuse_a_frame_of_another_time() {
    let scene = placed_scene();
    let mut two = TwoLevel::build(&scene, &Plan::split(&scene)).unwrap();
    let mut frame = scene.frame();
    scene.evaluate(0.5, &mut frame);
    frame.set_time(0.25);
    assert!(two.update(&frame).is_err());
}

/// The rule: composite_stage (80K static and 8.7K instanced triangles of 135K) gets the split,
/// every other scene the flat BVH (the smaller mixed scenes, the crowd with 11 % not deformed,
/// fully deforming scenes).
#[test]
fn auto_plan_splits_only_where_it_pays() {
    let stage_scene = load("composite_stage/composite_stage.glb", None);
    let stage = Plan::for_scene(&stage_scene);
    assert!(!stage.is_flat(), "{}", stage.describe());
    assert_eq!(
        stage,
        Plan {
            reason: stage.reason.clone(),
            flat_above_rays: Some(79883 + 8673),
            ..Plan::split(&stage_scene)
        }
    );
    assert_eq!(stage.instanced_triangles(), 8673, "{}", stage.describe());
    assert_eq!(stage.moving_triangles(), 134690 - 79883 - 8673);
    for file in [
        "khronos_BoxAnimated/BoxAnimated.glb",
        "khronos_CesiumMilkTruck/CesiumMilkTruck.glb",
        "bevy_animations_MoveThemAll/animations.gltf",
        "composite_crowd/composite_crowd.glb",
    ] {
        let p = Plan::for_scene(&load(file, None));
        assert!(p.is_flat(), "{file}: {}", p.describe());
        assert_eq!(p.parts[0].bottom, dynray::BottomKind::Bvh, "{file}");
    }
    // Nothing moves: the flat tree skips its refit, the split would only add trace.
    let bunny = Plan::for_scene(&load("static_stanford_bunny/stanford-bunny.obj", None));
    assert!(bunny.is_flat(), "{}", bunny.describe());
    let fox = Plan::for_scene(&load("khronos_Fox/Fox.glb", None));
    assert!(fox.is_flat());
    assert_eq!(fox.parts[0].bottom, dynray::BottomKind::Bvh);
    let twister = dynray::procedural::Procedural::Twister
        .build(4000, 1)
        .unwrap();
    let p = Plan::for_scene(&twister);
    assert!(p.is_flat());
    assert_eq!(p.parts[0].bottom, dynray::BottomKind::Bvh);
}

/// `auto`'s split leaves for the flat tree after a first traced frame of more rays than
/// `flat_above_rays`, and keeps the split otherwise; hits equal the brute force either way.
#[test]
fn auto_goes_flat_above_its_ray_count() {
    let scene = placed_scene();
    let res = 24;
    for (limit, flat) in [
        (Some(res as u64 * res as u64 - 1), true),
        (Some(u64::MAX), false),
    ] {
        let plan = Plan {
            flat_above_rays: limit,
            ..Plan::split(&scene)
        };
        let mut two = TwoLevel::build(&scene, &plan).unwrap();
        let mut brute = BruteF32::default();
        let mut frame = scene.frame();
        for (k, t) in times(&scene).into_iter().enumerate() {
            scene.evaluate(t, &mut frame);
            two.update(&frame).unwrap();
            brute.update(&frame).unwrap();
            let want_flat = flat && k > 0;
            assert_eq!(
                two.picked().is_some(),
                want_flat,
                "limit {limit:?} frame {k}"
            );
            let (rays, basis) = camera_rays(&scene, t, res);
            let mut sb = Default::default();
            let want: Vec<_> = rays
                .iter()
                .map(|r| brute.intersect(&frame, r, &mut sb))
                .collect();
            assert_eq!(
                tiles(&two, &frame, &basis, res, 8),
                want,
                "limit {limit:?} t={t}"
            );
        }
    }
}

/// Embree's instanced row on the shared scenes with rigid instances and on the placed scene:
/// every hit maps to a flat triangle of the mesh it names, and its disagreements with the f64
/// reference are classified (Embree tests object-space triangles with a transformed ray, not
/// watertight in dynray's sense); all but a few in a thousand agree.
#[cfg(feature = "embree")]
#[test]
fn embree_instanced_hits_map_to_flat_ids_and_are_classified() {
    use dynray::verify::{compare, Tally};
    use dynray::{EmbreeInstanced, Reference};
    let mut scenes = vec![("placed".to_string(), placed_scene())];
    for file in [
        "khronos_CesiumMilkTruck/CesiumMilkTruck.glb",
        "khronos_BoxAnimated/BoxAnimated.glb",
        "bevy_animations_MoveThemAll/animations.gltf",
    ] {
        scenes.push((file.to_string(), load(file, None)));
    }
    for (name, scene) in scenes {
        let mut e = EmbreeInstanced::build(&scene).unwrap();
        let mut frame = scene.frame();
        let mut tally = Tally::default();
        for t in times(&scene) {
            scene.evaluate(t, &mut frame);
            e.update(&frame).unwrap();
            let (rays, basis) = camera_rays(&scene, t, 32);
            let tiled = tiles(&e, &frame, &basis, 32, 16);
            let mut s = Default::default();
            for (r, got) in rays.iter().zip(&tiled) {
                // Embree's single-ray and 16-ray kernels may pick different neighbours at an
                // edge: both are classified.
                let single = e.intersect(&frame, r, &mut s);
                let want = Reference.intersect64(&frame, r).map(|h| h.hit);
                for h in [got, &single] {
                    if let Some(h) = h {
                        assert_eq!(frame.mesh_of(h.tri), h.mesh, "{name}");
                    }
                    let (v, err) = compare(&frame, r, h.as_ref(), want.as_ref());
                    tally.add(v, err);
                }
            }
        }
        println!("{name} embree-inst-16: {tally}");
        assert!(tally.agree > 0, "{name}: {tally}");
        assert!(tally.disagreements() * 200 <= tally.rays, "{name}: {tally}");
    }
}
