//! The 4-wide BVH: exactness against the f64 reference through every entry point (single rays,
//! 4-ray packets, tiles, any-hit), on procedural and real animated scenes over several frames
//! (refit and rebuild paths), subsets, and the hard cases the other structures are tested on.

mod common;
mod loaders_common;
use common::{planar_scene, quad, reference_hits, scene_rays, tally};

use dynray::glam::Vec3A;
use dynray::procedural::{Procedural, Rng};
use dynray::verify::Tally;
use dynray::{Accel, Bvh, BvhAccel, BvhMode, Counters, TileRays};
use dynray::{Aovs, RenderSettings, Renderer};
use dynray::{Frame, Scene};
use dynray::{Hit, Ray};

fn assert_clean(what: &str, t: &Tally) {
    eprintln!("{what}: {t:?}");
    assert_eq!(t.disagreements(), 0, "{what}: {t:?}");
    assert!(
        t.edge_ambiguous * 200 <= t.rays.max(200),
        "{what}: too many edge-ambiguous rays: {t:?}"
    );
}

#[derive(Clone, Copy, Debug)]
enum Path {
    Single,
    Packet4,
    Tile,
}

const PATHS: [Path; 3] = [Path::Single, Path::Packet4, Path::Tile];

/// Traces `rays` through one entry point (tiles need a common origin; otherwise one tile per
/// ray).
fn trace(acc: &BvhAccel, frame: &Frame, rays: &[Ray], path: Path) -> Vec<Option<Hit>> {
    match path {
        Path::Single => common::trace_single(acc, frame, rays),
        Path::Packet4 => common::trace_packets4(acc, frame, rays),
        Path::Tile => common::trace_tiles(acc, frame, rays),
    }
}

fn build(frame: &Frame) -> BvhAccel {
    let mut acc = BvhAccel::new(BvhMode::Rebuild);
    acc.update(frame).expect("build");
    acc.bvh.validate(frame).expect("validate");
    acc
}

/// Every path against the reference, and `occluded` against the reference's hit/miss.
fn check_acc(what: &str, acc: &BvhAccel, frame: &Frame, rays: &[Ray], want: &[Option<Hit>]) {
    for path in PATHS {
        let got = trace(acc, frame, rays, path);
        assert_clean(&format!("{what} {path:?}"), &tally(frame, rays, &got, want));
    }
    // Any hit and closest hit use the same kernel behind conservative boxes: they agree on
    // whether the ray hits at all.
    let mut s = Counters::default();
    for r in rays {
        let any = acc.occluded(frame, r, &mut s);
        let closest = acc.intersect(frame, r, &mut s).is_some();
        assert_eq!(any, closest, "{what}: occluded vs closest hit for {r:?}");
    }
}

fn check(what: &str, frame: &Frame, rays: &[Ray]) {
    let want = reference_hits(frame, rays);
    let acc = build(frame);
    check_acc(what, &acc, frame, rays, &want);
}

/// Frames of `scene` through the renderer (tiles) and every path, the tree refitted from frame
/// to frame (`Refit` mode) and rebuilt (`Rebuild` mode).
fn check_animation(name: &str, scene: &Scene, frames: u32, (w, h): (u32, u32)) -> [Tally; 2] {
    let mut frame = scene.frame();
    let mut accs = [
        BvhAccel::new(BvhMode::Refit),
        BvhAccel::new(BvhMode::Rebuild),
    ];
    let mut total = [Tally::default(), Tally::default()];
    for f in 0..frames {
        let t = scene.time_range().0
            + (scene.time_range().1 - scene.time_range().0) * f as f32 / (frames - 1).max(1) as f32;
        scene.evaluate(t, &mut frame);
        let rays = scene_rays(scene, t, w, h);
        let want = reference_hits(&frame, &rays);
        for (ai, acc) in accs.iter_mut().enumerate() {
            acc.update(&frame).expect("update");
            acc.bvh.validate(&frame).expect("validate after update");
            let settings = RenderSettings {
                width: w,
                height: h,
                tiles_per_thread: 3,
                aovs: Aovs::default(),
            };
            let mut r = Renderer::new();
            r.trace(&*acc, &frame, &scene.camera().at(t), &settings)
                .expect("trace");
            let got = r.hits_row_major();
            let tl = tally(&frame, &rays, &got, &want);
            assert_eq!(tl.disagreements(), 0, "{name} frame {f} {:?}", acc.mode);
            total[ai].merge(&tl);
            check_acc(&format!("{name} frame {f}"), acc, &frame, &rays, &want);
        }
    }
    for (ai, t) in total.iter().enumerate() {
        assert_clean(&format!("{name} {:?}", accs[ai].mode), t);
    }
    total
}

#[test]
fn procedural_scenes_refit_and_rebuild() {
    for p in Procedural::ALL {
        let scene = p.build(3_000, 11).expect("scene");
        let total = check_animation(p.name(), &scene, 5, (48, 48));
        assert!(total[0].agree > total[0].rays / 4, "scene mostly missed");
    }
}

#[test]
fn real_scenes_several_frames() {
    let assets = loaders_common::assets();
    for file in [
        "godot_mannequiny/mannequiny.glb",
        "khronos_Fox/Fox.glb",
        "seq_horse_gallop",
    ] {
        let path = assets.join(file);
        if !path.exists() {
            panic!("missing asset {}", path.display());
        }
        let scene = dynray::io::load_scene(&path, &Default::default()).expect("load");
        check_animation(file, &scene, 4, (40, 40));
    }
}

/// The refit keeps the topology: its SAH cost only grows away from the build, and a rebuild
/// resets it.
#[test]
fn refit_cost_and_rebuild_threshold() {
    let scene = Procedural::Explode.build(4_000, 3).expect("scene");
    let mut frame = scene.frame();
    scene.evaluate(scene.time_range().0, &mut frame);
    let mut acc = BvhAccel::new(BvhMode::Refit);
    acc.rebuild_ratio = f32::INFINITY;
    acc.update(&frame).expect("build");
    let c0 = acc.bvh.sah_cost();
    assert_eq!(c0, acc.bvh.built_cost());
    scene.evaluate(scene.time_range().1, &mut frame);
    acc.update(&frame).expect("refit");
    assert_eq!(acc.rebuilds, 1, "refit only");
    let grown = acc.bvh.sah_cost() / acc.bvh.built_cost();
    assert!(grown > 1.05, "explosion should degrade the tree: {grown}");
    // With a threshold below the growth, the same update rebuilds.
    let mut acc2 = BvhAccel::new(BvhMode::Refit);
    acc2.rebuild_ratio = 1.0 + (grown - 1.0) / 2.0;
    scene.evaluate(scene.time_range().0, &mut frame);
    acc2.update(&frame).expect("build");
    scene.evaluate(scene.time_range().1, &mut frame);
    acc2.update(&frame).expect("rebuild");
    assert_eq!(acc2.rebuilds, 2);
    assert!(acc2.bvh.sah_cost() <= acc2.bvh.built_cost());
}

/// A frame identical to the last one skips the refit; any moved vertex (even by one ulp, in the
/// same buffers) is refitted: the tree stays valid and its hits exact through still and moving
/// frames.
#[test]
fn unchanged_frames_skip_the_refit_moved_vertices_do_not() {
    let scene = Procedural::Twister.build(3_000, 4).expect("scene");
    let mut frame = scene.frame();
    scene.evaluate(scene.time_range().0, &mut frame);
    let rays = scene_rays(&scene, scene.time_range().0, 48, 48);
    let mut acc = BvhAccel::new(BvhMode::Refit);
    acc.rebuild_ratio = f32::INFINITY;
    acc.update(&frame).expect("build");
    let cost = acc.bvh.sah_cost();
    for _ in 0..2 {
        acc.update(&frame).expect("still frame");
        assert_eq!(acc.bvh.sah_cost(), cost);
        acc.bvh.validate(&frame).expect("validate still");
    }
    let i = frame.triangles()[frame.len() / 2][1] as usize;
    for step in [Vec3A::new(0.0, 0.0, 0.0), Vec3A::new(0.0, 0.5, 0.0)] {
        let p = frame.positions()[i];
        frame.positions_mut()[i] = Vec3A::new(f32::from_bits(p.x.to_bits() + 1), p.y, p.z) + step;
        acc.update(&frame).expect("moved vertex");
        assert_eq!(acc.rebuilds, 1, "refit only");
        acc.bvh.validate(&frame).expect("validate moved");
        let want = reference_hits(&frame, &rays);
        check_acc("moved vertex", &acc, &frame, &rays, &want);
    }
    assert_ne!(acc.bvh.sah_cost(), cost, "the moved vertex was refitted");
}

#[test]
fn subset_build_sees_only_its_triangles() {
    let scene = Procedural::Marbles.build(4_000, 5).expect("scene");
    let mut frame = scene.frame();
    scene.evaluate(0.3, &mut frame);
    let ids: Vec<u32> = (0..frame.len() as u32).filter(|i| i % 3 != 0).collect();
    let mut bvh = Bvh::default();
    bvh.build_subset(&frame, &ids);
    bvh.validate(&frame).expect("validate");
    assert_eq!(bvh.tri_count(), ids.len());
    // The subset's reference: the frame with the other triangles collapsed to a point.
    let sub = frame.clone();
    let keep: std::collections::HashSet<u32> = ids.iter().copied().collect();
    let tris: Vec<[u32; 3]> = frame
        .triangles()
        .iter()
        .enumerate()
        .map(|(i, t)| {
            if keep.contains(&(i as u32)) {
                *t
            } else {
                [0, 0, 0]
            }
        })
        .collect();
    let sub = Frame::new(
        sub.time(),
        sub.positions().to_vec(),
        tris.into(),
        sub.mesh_ranges().clone(),
    )
    .unwrap();
    let rays = scene_rays(&scene, 0.3, 40, 40);
    let want = reference_hits(&sub, &rays);
    let mut s = Counters::default();
    let got: Vec<_> = rays
        .iter()
        .map(|r| bvh.intersect(&frame, r, &mut s))
        .collect();
    assert_clean("subset", &tally(&sub, &rays, &got, &want));
    // Refit over the next frame, still the subset only.
    scene.evaluate(0.5, &mut frame);
    assert!(bvh.refit(&frame));
    bvh.validate(&frame).expect("validate refit");
    let sub2 = Frame::new(
        frame.time(),
        frame.positions().to_vec(),
        sub.triangles().clone(),
        frame.mesh_ranges().clone(),
    )
    .unwrap();
    let rays = scene_rays(&scene, 0.5, 40, 40);
    let want = reference_hits(&sub2, &rays);
    let got: Vec<_> = rays
        .iter()
        .map(|r| bvh.intersect(&frame, r, &mut s))
        .collect();
    assert_clean("subset refit", &tally(&sub2, &rays, &got, &want));
}

#[test]
fn flat_boxes_axis_parallel_rays_and_shared_edges() {
    let frame = planar_scene(8, 4, Vec3A::ZERO);
    let mut rng = Rng::new(9);
    let mut rays = Vec::new();
    for _ in 0..600 {
        let o = Vec3A::new(
            rng.range(-0.5, 4.5),
            rng.range(-0.5, 4.5),
            rng.range(-0.5, 4.5),
        );
        let k = rng.below(3) as usize;
        for sgn in [1.0f32, -1.0] {
            let mut d = Vec3A::ZERO;
            d[k] = sgn;
            rays.push(Ray::new(o, d));
            // Signed zeros in the other components.
            let mut d2 = Vec3A::splat(-0.0);
            d2[k] = sgn;
            rays.push(Ray::new(o, d2));
        }
    }
    // Axis-parallel rays through exact grid vertices and edges (shared by several triangles;
    // origins and paths on the flat boxes' slab planes).
    for i in 0..=8 {
        for j in 0..=8 {
            let (x, y) = (i as f32 * 0.5, j as f32 * 0.5);
            rays.push(Ray::new(Vec3A::new(x, y, 10.0), Vec3A::NEG_Z));
            rays.push(Ray::new(Vec3A::new(x, y, -10.0), Vec3A::Z));
            rays.push(Ray::new(Vec3A::new(-10.0, x, y), Vec3A::X));
            rays.push(Ray::new(Vec3A::new(x, -10.0, 1.0), Vec3A::Y));
        }
    }
    check("planar", &frame, &rays);
    // Common-origin tiles looking along the axes (mixed and zero direction signs).
    for d in [Vec3A::NEG_Z, Vec3A::X, Vec3A::new(0.3, 0.2, -1.0)] {
        let o = Vec3A::new(2.1, 1.9, 2.0) - d * 8.0;
        let rays: Vec<Ray> = (0..32 * 32)
            .map(|i| {
                let (x, y) = ((i % 32) as f32 / 31.0 - 0.5, (i / 32) as f32 / 31.0 - 0.5);
                let side = if d.z != 0.0 {
                    Vec3A::new(x, y, 0.0)
                } else {
                    Vec3A::new(0.0, x, y)
                };
                Ray::new(o, d + side * 0.6)
            })
            .collect();
        check(&format!("planar tile {d}"), &frame, &rays);
    }
}

#[test]
fn random_rays_inside_and_outside() {
    let scene = Procedural::Marbles.build(4_000, 7).expect("scene");
    let mut frame = scene.frame();
    scene.evaluate(0.3, &mut frame);
    let b = frame.bounds();
    let mut rng = Rng::new(3);
    let rays: Vec<Ray> = (0..3000)
        .map(|i| {
            let o = if i % 2 == 0 {
                b.center() + (rng.unit_vec() * b.extent().length())
            } else {
                Vec3A::new(
                    rng.range(b.min.x, b.max.x),
                    rng.range(b.min.y, b.max.y),
                    rng.range(b.min.z, b.max.z),
                )
            };
            let r = Ray::new(o, rng.unit_vec());
            // Some with finite ranges.
            if i % 5 == 0 {
                r.with_range(0.0, rng.range(0.0, 2.0))
            } else {
                r
            }
        })
        .collect();
    check("random", &frame, &rays);
    // A tile from inside the scene (the eye inside every root box), all direction signs.
    let o = b.center();
    let rays: Vec<Ray> = (0..48 * 48)
        .map(|i| {
            let (x, y) = ((i % 48) as f32 / 47.0 - 0.5, (i / 48) as f32 / 47.0 - 0.5);
            Ray::new(o, Vec3A::new(x * 3.0, y * 3.0, 1.0 - 2.0 * (i % 2) as f32))
        })
        .collect();
    check("eye inside", &frame, &rays);
}

#[test]
fn far_from_origin_no_cracks() {
    for off in [Vec3A::new(1e6, 1e6, 0.0), Vec3A::new(1e7, 0.0, 0.0)] {
        let (mut p, mut t) = (Vec::new(), Vec::new());
        let n = 64;
        for i in 0..n {
            for j in 0..n {
                let v = |x: u32, y: u32| off + Vec3A::new(x as f32, y as f32, 0.0);
                quad(
                    &mut p,
                    &mut t,
                    v(i, j),
                    v(i + 1, j),
                    v(i + 1, j + 1),
                    v(i, j + 1),
                );
            }
        }
        let frame = Frame::from_triangles(p, t).unwrap();
        let eye = off + Vec3A::new(32.0, 32.0, 10.0);
        let mut rays = Vec::new();
        for i in 0..=n {
            for j in 0..=n {
                let target = off + Vec3A::new(i as f32, j as f32, 0.0);
                rays.push(Ray::new(eye, target - eye));
            }
        }
        let want = reference_hits(&frame, &rays);
        let acc = build(&frame);
        for path in PATHS {
            let got = trace(&acc, &frame, &rays, path);
            let tl = tally(&frame, &rays, &got, &want);
            assert_eq!(tl.disagreements(), 0, "far {off} {path:?}: {tl:?}");
            // No cracks: every ray aimed at a vertex of the grid hits something.
            let ours = got.iter().filter(|h| h.is_some()).count();
            assert_eq!(ours, rays.len(), "crack at {off} {path:?}");
        }
    }
}

#[test]
fn degenerate_nan_empty_and_single() {
    let (frame, rays) = common::degenerate_case();
    check("degenerate", &frame, &rays);
    check(
        "needle",
        &frame,
        &[Ray::new(Vec3A::new(0.5, 5e-8, 2.0), Vec3A::NEG_Z)],
    );

    // A NaN vertex that becomes finite (and back): the refit must not keep a stale tree.
    let mut moving = frame.clone();
    let mut acc = BvhAccel::new(BvhMode::Refit);
    acc.update(&moving).expect("build");
    moving.positions_mut()[4] = Vec3A::new(0.2, 0.9, 0.0);
    acc.update(&moving).expect("update");
    assert_eq!(acc.rebuilds, 2, "a triangle became finite: rebuild");
    acc.bvh.validate(&moving).expect("validate");
    let want = reference_hits(&moving, &rays);
    check_acc("nan became finite", &acc, &moving, &rays, &want);
    moving.positions_mut()[6] = Vec3A::new(f32::NAN, 1.0, 0.0);
    acc.update(&moving).expect("update");
    assert_eq!(acc.rebuilds, 3, "a triangle became non-finite: rebuild");
    let want = reference_hits(&moving, &rays);
    check_acc("finite became nan", &acc, &moving, &rays, &want);

    // Empty scene, one triangle, all-coincident triangles.
    let empty = Frame::from_triangles(Vec::new(), Vec::new()).unwrap();
    let acc = build(&empty);
    for path in PATHS {
        let r = [Ray::new(Vec3A::ZERO, Vec3A::X)];
        assert!(trace(&acc, &empty, &r, path)[0].is_none());
    }
    let one = Frame::from_triangles(
        vec![
            Vec3A::new(-1.0, -1.0, 0.0),
            Vec3A::new(1.0, -1.0, 0.0),
            Vec3A::new(0.0, 1.0, 0.0),
        ],
        vec![[0, 1, 2]],
    )
    .unwrap();
    let rays: Vec<Ray> = (0..256)
        .map(|i| {
            let (x, y) = ((i % 16) as f32 / 7.5 - 1.0, (i / 16) as f32 / 7.5 - 1.0);
            Ray::new(Vec3A::new(0.0, 0.0, 3.0), Vec3A::new(x, y, -3.0))
        })
        .collect();
    check("one triangle", &one, &rays);
    let same = Frame::from_triangles(one.positions().to_vec(), vec![[0, 1, 2]; 500]).unwrap();
    check("500 coincident triangles (tie rule)", &same, &rays);
    // Invalid rays never hit.
    let acc = build(&one);
    let mut s = Counters::default();
    for r in [
        Ray::new(Vec3A::new(0.0, 0.0, 3.0), Vec3A::ZERO),
        Ray::new(Vec3A::new(f32::NAN, 0.0, 3.0), Vec3A::NEG_Z),
        Ray::new(
            Vec3A::new(0.0, 0.0, 3.0),
            Vec3A::new(0.0, f32::INFINITY, -1.0),
        ),
        Ray::new(Vec3A::new(0.0, 0.0, 3.0), Vec3A::NEG_Z).with_range(0.0, f32::NAN),
    ] {
        assert!(acc.intersect(&one, &r, &mut s).is_none());
        assert!(!acc.occluded(&one, &r, &mut s));
    }
    // A tile with invalid directions among valid ones, and a non-finite origin.
    let mut dirs: Vec<Vec3A> = rays.iter().map(|r| r.dir).collect();
    dirs[3] = Vec3A::ZERO;
    dirs[17] = Vec3A::new(f32::NAN, 0.0, -1.0);
    let tile = TileRays {
        origin: Vec3A::new(0.0, 0.0, 3.0),
        dirs: &dirs,
        width: 16,
        t_max: f32::INFINITY,
    };
    let mut out = vec![None; dirs.len()];
    acc.trace_tile(&one, &tile, &mut out, &mut s);
    for (i, d) in dirs.iter().enumerate() {
        let r = Ray::new(tile.origin, *d);
        assert_eq!(out[i], acc.intersect(&one, &r, &mut s), "tile lane {i}");
    }
    let bad = TileRays {
        origin: Vec3A::new(f32::INFINITY, 0.0, 3.0),
        ..tile
    };
    acc.trace_tile(&one, &bad, &mut out, &mut s);
    assert!(out.iter().all(|h| h.is_none()));
}

/// Tiles of odd sizes (partial packets and chunks, an incomplete last row) equal single rays
/// bit for bit, into an output holding stale hits (every ray's output is written, the packets
/// culled at the root and the misses included).
#[test]
fn tiles_equal_single_rays() {
    let scene = Procedural::Twister.build(5_000, 2).expect("scene");
    let mut frame = scene.frame();
    scene.evaluate(0.6, &mut frame);
    let acc = build(&frame);
    let basis = scene.camera().at(0.6).basis(61, 47);
    let mut s = Counters::default();
    for (w, h, extra) in [(61u32, 47u32, 0usize), (13, 9, 5), (1, 30, 0), (8, 8, 3)] {
        let mut dirs: Vec<Vec3A> = (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .map(|(x, y)| basis.dir(x * 61 / w.max(1), y * 47 / h.max(1)))
            .collect();
        dirs.extend((0..extra).map(|i| basis.dir(i as u32, 3)));
        for t_max in [f32::INFINITY, 3.0] {
            let tile = TileRays {
                origin: basis.eye,
                dirs: &dirs,
                width: w,
                t_max,
            };
            let stale = Hit {
                t: 1.0,
                tri: u32::MAX - 1,
                mesh: 7,
                u: 0.25,
                v: 0.25,
            };
            let mut out = vec![Some(stale); dirs.len()];
            acc.trace_tile(&frame, &tile, &mut out, &mut s);
            let mut misses = 0;
            for (i, o) in out.iter().enumerate() {
                let want = acc.intersect(&frame, &tile.ray(i), &mut s);
                misses += want.is_none() as usize;
                assert_eq!(*o, want, "{w}x{h} ray {i}");
            }
            assert!(misses > 0 || w * h < 64, "{w}x{h}: no miss tested");
        }
    }
}

/// Triangles that become collinear in a later frame (the tree is refitted, not rebuilt): the
/// raw f32 kernel hits some of them, the reference never does, and neither may the BVH.
#[test]
fn triangles_degenerate_after_refit() {
    let mut rng = Rng::new(0xde9);
    let (mut p, mut t, mut segs) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..150 {
        let a = Vec3A::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        );
        let mut step = || rng.below(7) as f32 - 3.0;
        let d = Vec3A::new(step(), step(), step()) * 0.125;
        if d == Vec3A::ZERO {
            continue;
        }
        let i = p.len() as u32;
        // Frame 0: a proper triangle; frame 1: collinear a, a + d, a + 2d.
        p.extend([a, a + d, a + d * 2.0 + Vec3A::new(0.05, -0.05, 0.02)]);
        t.push([i, i + 1, i + 2]);
        segs.push((a, d));
    }
    let mut frame = Frame::from_triangles(p, t).unwrap();
    let mut acc = BvhAccel::new(BvhMode::Refit);
    acc.update(&frame).expect("build");
    for (k, &(a, d)) in segs.iter().enumerate() {
        frame.positions_mut()[3 * k + 2] = a + d * 2.0;
    }
    acc.update(&frame).expect("refit");
    assert_eq!(acc.rebuilds, 1, "refitted, not rebuilt");
    let eye = Vec3A::new(0.3, 0.2, 4.0);
    let mut rays = Vec::new();
    let mut raw = 0;
    for &(a, d) in &segs {
        for j in 0..16 {
            let r = Ray::new(eye, a + d * (j as f32 / 8.0) - eye);
            let pre = dynray::kernels::RayPre::new(&r);
            raw += segs.iter().enumerate().any(|(k, _)| {
                let [v0, v1, v2] = frame.tri(k as u32);
                dynray::kernels::intersect_f32(&pre, v0, v1, v2).is_some()
            }) as usize;
            rays.push(r);
        }
    }
    assert!(raw > 50, "the raw kernel hits collinear triangles: {raw}");
    let want = reference_hits(&frame, &rays);
    check_acc("collinear after refit", &acc, &frame, &rays, &want);
}
