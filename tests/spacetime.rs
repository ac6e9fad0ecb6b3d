//! The space-time kd-tree against the f64 reference: every sampled frame of the procedural
//! scenes, cluster seams, near-singular cluster motion, the rigid decomposition, and the error
//! left between sampled frames (measured and printed).

mod common;

use common::scene_rays;
use dynray::procedural::Procedural;
use dynray::verify::{check_rays, Tally};
use dynray::Ray;
use dynray::{Accel, BruteF32, Counters, Reference, Scratch, TileRays};
use dynray::{Camera, CameraTrack, Frame, Keyframes, Mesh, MotionKind, Scene};
use dynray::{ClusterParams, PerFrameBoxKd, SpaceTimeKd, SpaceTimeParams};
use glam::Vec3A;
use std::sync::Arc;

fn trace<A: Accel>(a: &A, frame: &Frame, rays: &[Ray]) -> Vec<Option<dynray::Hit>> {
    let mut s = A::Scratch::default();
    rays.iter().map(|r| a.intersect(frame, r, &mut s)).collect()
}

/// The camera rays at `t` traced tile by tile with `trace_tile` (`tw × th` tiles), row-major.
fn trace_tiles<A: Accel>(
    a: &A,
    scene: &Scene,
    frame: &Frame,
    t: f32,
    res: u32,
    (tw, th): (u32, u32),
) -> Vec<Option<dynray::Hit>> {
    let b = scene.camera().at(t).basis(res, res);
    let mut out = vec![None; (res * res) as usize];
    let mut s = A::Scratch::default();
    for ty in (0..res).step_by(th as usize) {
        for tx in (0..res).step_by(tw as usize) {
            let (w, h) = (tw.min(res - tx), th.min(res - ty));
            let dirs: Vec<Vec3A> = (0..w * h).map(|i| b.dir(tx + i % w, ty + i / w)).collect();
            let tile = TileRays {
                origin: b.eye,
                dirs: &dirs,
                width: w,
                t_max: f32::INFINITY,
            };
            let mut hits = vec![None; dirs.len()];
            a.trace_tile(frame, &tile, &mut hits, &mut s);
            for (i, h) in hits.into_iter().enumerate() {
                out[((ty + i as u32 / w) * res + tx + i as u32 % w) as usize] = h;
            }
        }
    }
    out
}

/// The procedural scenes and triangle counts of the exactness tests.
const SCENES: [(Procedural, usize); 4] = [
    (Procedural::Twister, 4000),
    (Procedural::Wave, 4000),
    (Procedural::Marbles, 4000),
    (Procedural::Explode, 2000),
];

fn params(sampled: usize) -> SpaceTimeParams {
    SpaceTimeParams {
        sampled_frames: sampled,
        cluster: ClusterParams::default(),
        segment_frames: 0,
    }
}

/// Checks every sampled frame of `scene`; returns the merged tally.
fn check_sampled(scene: &Scene, st: &mut SpaceTimeKd, res: u32) -> Tally {
    let mut total = Tally::default();
    let mut frame = scene.frame();
    for &t in st.sampled_times().to_vec().iter() {
        scene.evaluate(t, &mut frame);
        st.update(&frame).unwrap();
        let rays = scene_rays(scene, t, res, res);
        let hits = trace(st, &frame, &rays);
        let (tally, bad) = check_rays(&frame, &rays, &hits);
        assert_eq!(
            tally.disagreements(),
            0,
            "{} t={t}: {tally} first bad {:?}",
            scene.name(),
            bad.first()
        );
        assert!(hits.iter().any(|h| h.is_some()), "camera sees nothing");
        total.merge(&tally);
    }
    assert!(
        total.edge_ambiguous * 200 <= total.rays,
        "too many edge-ambiguous: {total}"
    );
    total
}

#[test]
fn agrees_with_reference_at_every_sampled_frame() {
    for (p, n) in SCENES {
        let scene = p.build(n, 3).unwrap();
        let mut st = SpaceTimeKd::build(&scene, params(8)).unwrap();
        let tally = check_sampled(&scene, &mut st, 64);
        println!(
            "{} {} tris: {} clusters, {}",
            scene.name(),
            scene.triangle_count(),
            st.cluster_count(),
            tally
        );
    }
}

/// At time `t`: the `res²` camera rays traced as tiles of `tiles` equal the single rays hit for
/// hit and agree with the reference; returns the tally and the number of hits.
fn tiles_match_rays(
    st: &mut SpaceTimeKd,
    scene: &Scene,
    frame: &mut Frame,
    t: f32,
    res: u32,
    tiles: (u32, u32),
) -> (Tally, u64) {
    scene.evaluate(t, frame);
    st.update(frame).unwrap();
    let rays = scene_rays(scene, t, res, res);
    let single = trace(st, frame, &rays);
    let tiled = trace_tiles(st, scene, frame, t, res, tiles);
    for (k, (a, b)) in single.iter().zip(&tiled).enumerate() {
        assert_eq!(a, b, "{} t={t} ray {k} tiles {tiles:?}", scene.name());
    }
    let (tally, bad) = check_rays(frame, &rays, &tiled);
    assert_eq!(
        tally.disagreements(),
        0,
        "{} t={t}: {tally} {:?}",
        scene.name(),
        bad.first()
    );
    (tally, tiled.iter().filter(|h| h.is_some()).count() as u64)
}

/// Tiles (4-ray packets, sub-tile cluster culling) give the single-ray hits bit for bit, so they
/// agree with the reference too; ragged tile sizes exercise partial packets and sub-tiles.
#[test]
fn tiles_and_packets_equal_single_rays() {
    for (p, n) in SCENES {
        let scene = p.build(n, 2).unwrap();
        let mut st = SpaceTimeKd::build(&scene, params(6)).unwrap();
        let mut frame = scene.frame();
        let mut total = Tally::default();
        for (i, &t) in st.sampled_times().to_vec().iter().enumerate().step_by(2) {
            let tiles = [(32, 32), (13, 7), (1, 5), (72, 72)][i % 4];
            let (tally, _) = tiles_match_rays(&mut st, &scene, &mut frame, t, 72, tiles);
            total.merge(&tally);
        }
        println!("{} tiles: {total}", scene.name());
    }
}

#[test]
fn every_frame_of_the_scene_is_exact_with_default_sampling() {
    // sampled_frames = 0 samples every frame of the animation: each frame time is exact.
    let scene = Procedural::Twister.build(1500, 1).unwrap();
    let mut st = SpaceTimeKd::build(&scene, SpaceTimeParams::default()).unwrap();
    assert_eq!(st.sampled_times().len(), scene.frame_count() as usize);
    let mut frame = scene.frame();
    let mut total = Tally::default();
    for f in (0..scene.frame_count()).step_by(7) {
        let t = scene.frame_time(f);
        scene.evaluate(t, &mut frame);
        st.update(&frame).unwrap();
        let rays = scene_rays(&scene, t, 32, 32);
        let hits = trace(&st, &frame, &rays);
        let (tally, _) = check_rays(&frame, &rays, &hits);
        assert_eq!(tally.disagreements(), 0, "frame {f}: {tally}");
        total.merge(&tally);
    }
    println!("twister every frame: {total}");
}

#[test]
fn rigid_marbles_decompose_into_one_cluster_per_object() {
    let scene = Procedural::Marbles.build(2000, 5).unwrap();
    let st = SpaceTimeKd::build(&scene, params(10)).unwrap();
    // Objects: the floor (triangles 0..2), then marbles of equal triangle count.
    let marbles = 16usize;
    let per = (scene.triangle_count() - 2) / marbles;
    assert_eq!(2 + per * marbles, scene.triangle_count());
    let object = |t: usize| if t < 2 { 0 } else { 1 + (t - 2) / per };
    let co = st.cluster_of();
    println!("history: {:?}", st.prep_stats().history);
    let mut cluster_of_object = vec![None; marbles + 1];
    let mut object_of_cluster = vec![None; st.cluster_count()];
    for (t, &c) in co.iter().enumerate() {
        let o = object(t);
        assert_eq!(
            *cluster_of_object[o].get_or_insert(c),
            c,
            "object {o} split over clusters"
        );
        assert_eq!(
            *object_of_cluster[c as usize].get_or_insert(o),
            o,
            "cluster {c} mixes objects"
        );
    }
    assert_eq!(st.cluster_count(), marbles + 1);
    println!("history: {:?}", st.prep_stats().history);
    // Zero residual: every vertex is M(t)·v(t0) within f32 rounding.
    let mut frame = scene.frame();
    let rest = frame.positions().to_vec();
    let mut max_err: f64 = 0.0;
    for (f, &t) in st.sampled_times().iter().enumerate() {
        scene.evaluate(t, &mut frame);
        let tr: Vec<_> = st.transforms_at(f).copied().collect();
        for (tri, &c) in scene.triangles().iter().zip(co) {
            for &v in tri {
                let p = tr[c as usize].apply(rest[v as usize].as_dvec3());
                let e = (p - frame.positions()[v as usize].as_dvec3()).length();
                if e > 1e-5 {
                    println!("f {f} cluster {c} err {e} {:?}", tr[c as usize]);
                }
                max_err = max_err.max(e);
            }
        }
    }
    println!("max residual {max_err:e}");
    assert!(max_err < 1e-5, "residual {max_err}");
}

/// Rigid connected pieces become the clusters at once (one growth step); the growth alone
/// (components off) reaches the same partition in many steps; a scene of more rigid pieces than
/// `max_clusters` still gets one cluster per piece; tiny fragments are left to the growth.
#[test]
fn rigid_components_are_the_clusters() {
    let scene = Procedural::Marbles.build(2000, 5).unwrap();
    let mut parts = Vec::new();
    for max_components in [4096, 0] {
        let p = SpaceTimeParams {
            sampled_frames: 10,
            cluster: ClusterParams {
                max_components,
                ..ClusterParams::default()
            },
            segment_frames: 0,
        };
        let st = SpaceTimeKd::build(&scene, p).unwrap();
        let steps = st.prep_stats().history.len();
        assert_eq!(st.cluster_count(), 17);
        assert_eq!(steps == 1, max_components > 0, "{steps} growth steps");
        // The partition, canonically numbered by first triangle.
        let mut map = std::collections::HashMap::new();
        let part: Vec<usize> = st
            .cluster_of()
            .iter()
            .map(|&c| {
                let n = map.len();
                *map.entry(c).or_insert(n)
            })
            .collect();
        parts.push(part);
    }
    assert_eq!(parts[0], parts[1]);
    let many = Procedural::Marbles.build(24000, 1).unwrap();
    let st = SpaceTimeKd::build(&many, params(4)).unwrap();
    assert_eq!(st.cluster_count(), 41, "40 marbles and the floor");
    let mut st = st;
    let tally = check_sampled(&many, &mut st, 48);
    println!("marbles 24K: {} clusters, {tally}", st.cluster_count());
    // Fragments of a triangle or two (explode) are not taken as clusters: the growth runs.
    let frags = Procedural::Explode.build(2000, 1).unwrap();
    let st = SpaceTimeKd::build(&frags, params(4)).unwrap();
    assert!(st.cluster_count() <= ClusterParams::default().max_clusters);
    assert!(st.prep_stats().history.len() > 1);
}

#[test]
fn rays_at_vertices_and_edges_on_cluster_seams_hit() {
    let scene = Procedural::Twister.build(4000, 1).unwrap();
    let st0 = SpaceTimeKd::build(&scene, params(6)).unwrap();
    assert!(
        st0.cluster_count() > 1,
        "twister should split into clusters"
    );
    let co = st0.cluster_of().to_vec();
    // Seam edges: edges whose two triangles lie in different clusters.
    let mut edges = std::collections::HashMap::new();
    for (i, t) in scene.triangles().iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            edges
                .entry((a.min(b), a.max(b)))
                .or_insert_with(Vec::new)
                .push(i);
        }
    }
    let seams: Vec<(u32, u32)> = edges
        .iter()
        .filter(|(_, ts)| ts.len() == 2 && co[ts[0]] != co[ts[1]])
        .map(|(e, _)| *e)
        .collect();
    assert!(seams.len() > 20, "only {} seam edges", seams.len());
    let mut st = st0;
    let mut frame = scene.frame();
    let mut rays_total = 0;
    let mut ref_hits = 0;
    let mut hits_found = 0;
    for &t in st.sampled_times().to_vec().iter() {
        scene.evaluate(t, &mut frame);
        st.update(&frame).unwrap();
        let eye = scene.camera().at(t).eye;
        let mut rays = Vec::new();
        for &(a, b) in &seams {
            let (pa, pb) = (frame.positions()[a as usize], frame.positions()[b as usize]);
            for target in [pa, (pa + pb) * 0.5, pa * 0.25 + pb * 0.75] {
                rays.push(Ray::new(eye, target - eye));
            }
        }
        let hits = trace(&st, &frame, &rays);
        // The same rays as 8-wide tiles (common origin: 4-ray packets) give the same hits.
        let n8 = rays.len() / 8 * 8;
        let dirs: Vec<Vec3A> = rays[..n8].iter().map(|r| r.dir).collect();
        let tile = TileRays {
            origin: eye,
            dirs: &dirs,
            width: 8,
            t_max: f32::INFINITY,
        };
        let mut tiled = vec![None; n8];
        st.trace_tile(
            &frame,
            &tile,
            &mut tiled,
            &mut <SpaceTimeKd as Accel>::Scratch::default(),
        );
        assert_eq!(tiled[..], hits[..n8], "seam rays as tiles at t={t}");
        for (r, h) in rays.iter().zip(&hits) {
            // The point aimed at is on the surface: whenever the f64 reference hits (the f32 ray
            // may pass just outside a silhouette), the structure hits too, at or before it.
            // The world-space f32 watertight kernel over all triangles (brute force) is the
            // bar: the structure must find exactly its hit, seams or not.
            let brute = BruteF32::default().intersect(&frame, r, &mut Counters::default());
            assert_eq!(*h, brute, "seam ray at t={t}: {r:?}");
            if Reference.intersect64(&frame, r).is_none() {
                continue;
            }
            ref_hits += 1;
            if h.is_some_and(|h| h.t <= 1.0 + 1e-4) {
                hits_found += 1;
            }
        }
        // Against f64, the disagreements are those of the f32 kernel itself (asserted equal to
        // brute force above), at vertices the f32 test rounds differently.
        let (tally, _) = check_rays(&frame, &rays, &hits);
        println!("t={t}: {tally}");
        rays_total += rays.len();
    }
    println!(
        "{} seam edges, {rays_total} seam rays, {ref_hits} hit in f64, {hits_found} of those hit",
        seams.len()
    );
    // Misses where f64 hits are f32 rounding at a silhouette vertex (the brute-force kernel
    // misses them too, and `check_rays` counts them as edge-ambiguous): rare.
    assert!(
        ref_hits * 10 >= rays_total * 9,
        "{ref_hits} of {rays_total}"
    );
    assert!(
        hits_found * 100 >= ref_hits * 99,
        "{hits_found} of {ref_hits}"
    );
}

/// A wavy sheet that collapses to a plane (scale 1e-7 in y) at the middle key and recovers.
fn collapsing_scene() -> Scene {
    let mut rest = Vec::new();
    let mut tris = Vec::new();
    let n = 12;
    for obj in 0..1 {
        let base = rest.len() as u32;
        let x0 = obj as f32 * 2.0;
        for j in 0..=n {
            for i in 0..=n {
                let (u, v) = (i as f32 / n as f32, j as f32 / n as f32);
                // A wavy sheet, so the cluster is not planar at rest.
                rest.push(Vec3A::new(x0 + u, 0.3 * (6.0 * u).sin() * v, v - 0.5));
            }
        }
        for j in 0..n {
            for i in 0..n {
                let a = base + j * (n + 1) + i;
                tris.push([a, a + 1, a + n + 2]);
                tris.push([a, a + n + 2, a + n + 1]);
            }
        }
    }
    let half = 0;
    let squash = |s: f32| -> Vec<Vec3A> {
        rest.iter()
            .enumerate()
            .map(|(i, p)| {
                if i >= half {
                    Vec3A::new(p.x, p.y * s, p.z)
                } else {
                    *p
                }
            })
            .collect()
    };
    let keys = vec![squash(1.0), squash(1e-7), squash(1.0)];
    let anim = Keyframes::new(vec![0.0, 1.0, 2.0], keys, MotionKind::Deforming).unwrap();
    let nt = tris.len() as u32;
    let nv = rest.len() as u32;
    Scene::new(
        "collapse",
        vec![Mesh {
            name: "sheets".into(),
            color: [1.0; 3],
            tris: 0..nt,
            verts: 0..nv,
        }],
        tris,
        Arc::new(anim),
        CameraTrack::Fixed(Camera {
            eye: Vec3A::new(1.5, 3.0, 0.2),
            target: Vec3A::new(1.5, 0.0, 0.0),
            up: Vec3A::Z,
            vfov_deg: 60.0,
            ortho: None,
        }),
        (0.0, 2.0),
        2.0,
    )
    .unwrap()
}

#[test]
fn near_singular_cluster_motion_is_handled() {
    let scene = collapsing_scene();
    // Samples at 0, 0.5, 1, 1.5, 2: frame 1.0 is the collapsed one.
    let mut st = SpaceTimeKd::build(&scene, params(5)).unwrap();
    println!("{:?}", st.prep_stats());
    assert!(
        st.prep_stats().translation_fallbacks > 0,
        "the collapsed fit was not detected"
    );
    for f in 0..st.sampled_times().len() {
        for m in st.transforms_at(f) {
            assert!(m.m.is_finite() && m.b.is_finite());
            assert!(
                m.is_well_conditioned(),
                "kept a near-singular transform {m:?}"
            );
        }
    }
    for tree in st.trees() {
        assert!(tree.bounds.is_finite());
    }
    let tally = check_sampled(&scene, &mut st, 48);
    println!("collapse: {} clusters, {tally}", st.cluster_count());
}

#[test]
fn in_between_times_error_against_sampled_frames() {
    // Not guaranteed between samples: measure the disagreements at mid-sample times as a
    // function of the number of sampled frames.
    let scene = Procedural::Twister.build(3000, 2).unwrap();
    let mut frame = scene.frame();
    let mut rates = Vec::new();
    for n in [3usize, 5, 9, 17] {
        let mut st = SpaceTimeKd::build(&scene, params(n)).unwrap();
        let times = st.sampled_times().to_vec();
        let mut tally = Tally::default();
        for w in times.windows(2).take(4) {
            let t = 0.5 * (w[0] + w[1]);
            scene.evaluate(t, &mut frame);
            st.update(&frame).unwrap();
            let rays = scene_rays(&scene, t, 48, 48);
            let hits = trace(&st, &frame, &rays);
            tally.merge(&check_rays(&frame, &rays, &hits).0);
        }
        println!(
            "sampled {n:2}: {} clusters, in-between: {tally}",
            st.cluster_count()
        );
        rates.push(tally.disagreements() as f64 / tally.rays as f64);
    }
    // Between samples the motion is not linear, so 3 samples leave errors; the bounds tighten with
    // sampling, and 17 samples leave fewer than 1 %.
    assert!(
        rates[0] > 0.0,
        "3 samples should leave disagreements: {rates:?}"
    );
    assert!(rates[3] < rates[0] && rates[3] < 0.01, "{rates:?}");
}

/// `scene`'s animation resampled as keyframes (linear between keys) at `keys` evenly spread times.
fn keyframed(scene: &Scene, keys: usize) -> Scene {
    let (a, b) = scene.time_range();
    let times: Vec<f32> = (0..keys)
        .map(|i| a + (b - a) * i as f32 / (keys - 1) as f32)
        .collect();
    let mut frame = scene.frame();
    let poses = times
        .iter()
        .map(|&t| {
            scene.evaluate(t, &mut frame);
            frame.positions().to_vec()
        })
        .collect();
    let keys = Keyframes::new(times, poses, scene.animation().motion()).unwrap();
    let name = format!("{} keyframed", scene.name());
    scene.with_animation(name, Arc::new(keys)).unwrap()
}

/// Keyframes linear between keys, sampled at the keys: the bounds hold at every time (module
/// docs), so in-between times are exact too (single rays and tiles).
#[test]
fn keyframed_scenes_are_exact_between_keys() {
    for (p, n, keys) in [
        (Procedural::Twister, 3000, 5),
        (Procedural::Wave, 3000, 4),
        (Procedural::Explode, 1500, 4),
    ] {
        let scene = keyframed(&p.build(n, 2).unwrap(), keys);
        let mut st = SpaceTimeKd::build(&scene, params(0)).unwrap();
        assert!(st.exact_between_samples());
        assert_eq!(st.sampled_times().len(), keys);
        let mut frame = scene.frame();
        let mut total = Tally::default();
        let times = st.sampled_times().to_vec();
        for w in times.windows(2) {
            for s in [0.13f32, 0.5, 0.91] {
                let t = w[0] + (w[1] - w[0]) * s;
                scene.evaluate(t, &mut frame);
                st.update(&frame).unwrap();
                let rays = scene_rays(&scene, t, 40, 40);
                let hits = trace(&st, &frame, &rays);
                let (tally, bad) = check_rays(&frame, &rays, &hits);
                assert_eq!(
                    tally.disagreements(),
                    0,
                    "{} t={t}: {tally} {:?}",
                    scene.name(),
                    bad.first()
                );
                assert_eq!(hits, trace_tiles(&st, &scene, &frame, t, 40, (16, 16)));
                total.merge(&tally);
            }
        }
        println!("{}: {} clusters, {total}", scene.name(), st.cluster_count());
    }
}

#[test]
fn per_frame_baseline_agrees_and_update_reuses_buffers() {
    let scene = Procedural::Wave.build(3000, 1).unwrap();
    let mut frame = scene.frame();
    let mut base = PerFrameBoxKd::default();
    let mut st = SpaceTimeKd::build(&scene, params(4)).unwrap();
    let mut caps = Vec::new();
    for &t in st.sampled_times().to_vec().iter() {
        scene.evaluate(t, &mut frame);
        base.update(&frame).unwrap();
        let stats = st.update(&frame).unwrap();
        caps.push(stats.memory_bytes);
        let rays = scene_rays(&scene, t, 40, 40);
        let hits = trace(&base, &frame, &rays);
        let (tally, _) = check_rays(&frame, &rays, &hits);
        assert_eq!(tally.disagreements(), 0, "baseline: {tally}");
        // occluded agrees with intersect.
        let mut s = <SpaceTimeKd as Accel>::Scratch::default();
        for r in rays.iter().step_by(7) {
            assert_eq!(
                st.occluded(&frame, r, &mut s),
                st.intersect(&frame, r, &mut s).is_some()
            );
        }
        let _ = s.counters();
    }
    assert!(caps.windows(2).skip(1).all(|w| w[0] == w[1]), "{caps:?}");
    // A frame of another scene is an error, not a panic.
    let other = Procedural::Wave.build(500, 1).unwrap().frame();
    assert!(st.update(&other).is_err());
}

/// Counters (with `--features stats`) and memory against the box kd-tree rebuilt per frame; also
/// checks both against the reference on the frames it measures.
#[test]
fn counters_and_memory_against_per_frame_kd() {
    for (p, n) in [
        (Procedural::Twister, 6000),
        (Procedural::Marbles, 6000),
        (Procedural::Wave, 6000),
        (Procedural::Explode, 3000),
    ] {
        let scene = p.build(n, 1).unwrap();
        let mut st = SpaceTimeKd::build(&scene, SpaceTimeParams::default()).unwrap();
        let mut base = PerFrameBoxKd::default();
        let mut frame = scene.frame();
        let (mut cs, mut cb) = (
            <SpaceTimeKd as Accel>::Scratch::default(),
            <PerFrameBoxKd as Accel>::Scratch::default(),
        );
        let mut base_mem = 0usize;
        let nf = scene.frame_count();
        let mut st_mem = 0;
        for f in [0, nf / 3, 2 * nf / 3] {
            let t = scene.frame_time(f);
            scene.evaluate(t, &mut frame);
            st_mem = st.update(&frame).unwrap().memory_bytes;
            base_mem = base.update(&frame).unwrap().memory_bytes;
            let rays = scene_rays(&scene, t, 64, 64);
            let hs: Vec<_> = rays
                .iter()
                .map(|r| st.intersect(&frame, r, &mut cs))
                .collect();
            let hb: Vec<_> = rays
                .iter()
                .map(|r| base.intersect(&frame, r, &mut cb))
                .collect();
            assert_eq!(check_rays(&frame, &rays, &hs).0.disagreements(), 0);
            assert_eq!(check_rays(&frame, &rays, &hb).0.disagreements(), 0);
        }
        let (a, b) = (cs.counters(), cb.counters());
        let per = |x: u64, r: u64| x as f64 / r.max(1) as f64;
        let prep = st.prep_stats();
        println!(
            "| {} | {} | {} | {:.2}+{:.2} s | {:.1} / {:.1} | {:.1} / {:.1} | {:.2} MB / {} × {:.2} MB |",
            scene.name(),
            scene.triangle_count(),
            st.cluster_count(),
            prep.decompose_s,
            prep.build_s,
            per(a.steps, a.rays),
            per(b.steps, b.rays),
            per(a.tri_tests, a.rays),
            per(b.tri_tests, b.rays),
            st_mem as f64 / 1e6,
            nf,
            base_mem as f64 / 1e6,
        );
        // The notes' memory argument: one space-time structure against one tree per frame.
        assert!(
            st_mem < nf as usize * base_mem,
            "{}: {st_mem} bytes against {nf} x {base_mem}",
            scene.name()
        );
        // The notes' cost: 1.2-6x the ray-triangle tests of per-frame trees (more on the
        // deforming sheet); counted only with `--features stats`.
        if cfg!(feature = "stats") {
            assert!(a.rays > 0 && b.rays > 0 && a.steps > 0 && b.tri_tests > 0);
            let ratio = per(a.tri_tests, a.rays) / per(b.tri_tests, b.rays);
            assert!(
                (0.5..=12.0).contains(&ratio),
                "{}: tests per ray {ratio:.2}x the per-frame tree's",
                scene.name()
            );
        }
    }
}

/// The frustum path of tiles (sub-tile beams culling clusters, rest-space beams and entry points
/// inside the cluster trees) gives the single-ray hits ray by ray: every sampled frame of
/// twister, marbles, wave and explode, full 16×16 sub-tiles and ragged ones, cameras outside
/// and inside the scene (origins inside cluster boxes), and in-between times of keyframed
/// versions (the fat ray widened by `ε(t)`).
#[test]
fn frustum_tiles_equal_single_rays() {
    for (p, n) in SCENES {
        let base = p.build(n, 2).unwrap();
        for inside in [false, true] {
            let mut scene = keyframed(&base, 4);
            if inside {
                // Eye near the scene's centre, looking along a diagonal (mixed-sign directions).
                let mut frame = scene.frame();
                scene.evaluate(0.0, &mut frame);
                let b = frame.bounds();
                let eye = (b.min + b.max) * 0.5 + (b.max - b.min) * Vec3A::new(0.11, 0.23, 0.07);
                let target = eye + Vec3A::new(1.0, -0.6, 0.8);
                scene.set_camera(CameraTrack::Fixed(Camera {
                    eye,
                    target,
                    up: Vec3A::Y,
                    vfov_deg: 70.0,
                    ortho: None,
                }));
            }
            let mut st = SpaceTimeKd::build(&scene, params(0)).unwrap();
            let mut frame = scene.frame();
            let keys = st.sampled_times().to_vec();
            let mut times = keys.clone();
            times.extend(keys.windows(2).map(|w| w[0] + (w[1] - w[0]) * 0.37));
            let mut total = Tally::default();
            let mut hits = 0;
            for (i, &t) in times.iter().enumerate() {
                let tiles = [(64, 64), (48, 16), (23, 37), (16, 16)][i % 4];
                let (tally, h) = tiles_match_rays(&mut st, &scene, &mut frame, t, 64, tiles);
                hits += h;
                total.merge(&tally);
            }
            assert!(
                hits > total.rays / 20,
                "{}: {hits} hits, {total}",
                scene.name()
            );
            println!(
                "{} inside={inside}: {} clusters, {total}",
                scene.name(),
                st.cluster_count()
            );
        }
    }
}

/// Time segments: every sampled frame of every scene stays exact (single rays and tiles equal
/// ray by ray), the segments share their boundary samples, and a keyframed scene stays exact
/// between its keys.
#[test]
fn time_segments_are_exact() {
    for (k, (p, n)) in SCENES.into_iter().enumerate() {
        let scene = p.build(n / 2, 2).unwrap();
        let seg = 2 + k % 2;
        let mut st = SpaceTimeKd::build(
            &scene,
            SpaceTimeParams {
                segment_frames: seg,
                ..params(8)
            },
        )
        .unwrap();
        let parts = st.segments();
        assert_eq!(parts.len(), 7usize.div_ceil(seg), "{}", scene.name());
        for w in parts.windows(2) {
            assert_eq!(w[0].sampled_times().last(), w[1].sampled_times().first());
        }
        assert!(parts.iter().all(|p| p.sampled_times().len() <= seg + 1));
        let tally = check_sampled(&scene, &mut st, 40);
        let mut frame = scene.frame();
        for &t in st.sampled_times().to_vec().iter().step_by(3) {
            scene.evaluate(t, &mut frame);
            st.update(&frame).unwrap();
            let rays = scene_rays(&scene, t, 40, 40);
            assert_eq!(
                trace(&st, &frame, &rays),
                trace_tiles(&st, &scene, &frame, t, 40, (32, 32)),
                "{} t={t}",
                scene.name()
            );
        }
        println!("{} segments of {seg}: {tally}", scene.name());
    }
    let scene = keyframed(&Procedural::Wave.build(2000, 2).unwrap(), 5);
    let mut st = SpaceTimeKd::build(
        &scene,
        SpaceTimeParams {
            segment_frames: 1,
            ..params(0)
        },
    )
    .unwrap();
    assert!(st.exact_between_samples());
    assert_eq!(st.segments().len(), 4);
    let mut frame = scene.frame();
    for t in [0.0f32, 0.1, 0.37, 0.5, 0.77, 0.99, 1.0] {
        let (a, b) = scene.time_range();
        let t = a + (b - a) * t;
        scene.evaluate(t, &mut frame);
        st.update(&frame).unwrap();
        let rays = scene_rays(&scene, t, 40, 40);
        let hits = trace(&st, &frame, &rays);
        let (tally, bad) = check_rays(&frame, &rays, &hits);
        assert_eq!(tally.disagreements(), 0, "t={t}: {tally} {:?}", bad.first());
        assert_eq!(hits, trace_tiles(&st, &scene, &frame, t, 40, (16, 16)));
    }
}
