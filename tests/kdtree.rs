//! kd-tree against the f64 reference: procedural scenes over several frames in all three
//! traversal modes, build invariants, and the hard cases of docs/algorithms.md §7.

mod common;
use common::{planar_scene, quad, reference_hits, tally};

use dynray::glam::Vec3A;
use dynray::procedural::{Procedural, Rng};
use dynray::verify::Tally;
use dynray::Frame;
use dynray::Ray4;
use dynray::{Aabb, Hit, Ray};
use dynray::{Accel, Counters, TileRays};
use dynray::{Aovs, RenderSettings, Renderer};
use dynray::{BoxPrims, KdMode, KdParams, KdTree, KdTreeAccel, TriangleBoxPrims, TrianglePrims};

const MODES: [KdMode; 3] = [KdMode::Single, KdMode::Packet, KdMode::Frustum];

fn assert_clean(what: &str, t: &Tally) {
    eprintln!("{what}: {t:?}");
    assert_eq!(t.disagreements(), 0, "{what}: {t:?}");
    assert!(
        t.edge_ambiguous * 200 <= t.rays.max(200),
        "{what}: too many edge-ambiguous rays: {t:?}"
    );
}

/// Traces `rays` one by one, as 4-ray packets, or (they must share an origin) as one tile.
fn trace_all(acc: &KdTreeAccel, frame: &Frame, rays: &[Ray], mode: KdMode) -> Vec<Option<Hit>> {
    match mode {
        KdMode::Single => common::trace_single(acc, frame, rays),
        KdMode::Packet => common::trace_packets4(acc, frame, rays),
        _ => common::trace_tiles(acc, frame, rays),
    }
}

fn build(frame: &Frame, mode: KdMode) -> KdTreeAccel {
    let mut acc = KdTreeAccel::new(mode);
    acc.update(frame).expect("build");
    acc.tree.validate(&TrianglePrims(frame)).expect("validate");
    acc
}

fn check_modes(what: &str, frame: &Frame, rays: &[Ray]) {
    let want = reference_hits(frame, rays);
    for mode in MODES {
        let acc = build(frame, mode);
        let got = trace_all(&acc, frame, rays, mode);
        assert_clean(
            &format!("{what} {mode:?}"),
            &tally(frame, rays, &got, &want),
        );
    }
}

#[test]
fn procedural_scenes_five_frames_all_modes() {
    let (w, h) = (48u32, 48u32);
    for p in Procedural::ALL {
        let scene = p.build(3_000, 11).expect("scene");
        let mut frame = scene.frame();
        let mut total = [Tally::default(), Tally::default(), Tally::default()];
        for f in 0..5 {
            let t = scene.time_range().0
                + (scene.time_range().1 - scene.time_range().0) * f as f32 / 4.0;
            scene.evaluate(t, &mut frame);
            let cam = scene.camera().at(t);
            let basis = cam.basis(w, h);
            let rays: Vec<Ray> = (0..h)
                .flat_map(|y| (0..w).map(move |x| (x, y)))
                .map(|(x, y)| Ray::new(basis.eye, basis.dir(x, y)))
                .collect();
            let want = reference_hits(&frame, &rays);
            for (mi, mode) in MODES.into_iter().enumerate() {
                let mut acc = KdTreeAccel::new(mode);
                acc.update(&frame).expect("build");
                acc.tree.validate(&TrianglePrims(&frame)).expect("validate");
                // The renderer's tiles (trace_tile per mode), row-major.
                let settings = RenderSettings {
                    width: w,
                    height: h,
                    tiles_per_thread: 3,
                    aovs: Aovs::default(),
                };
                let mut r = Renderer::new();
                r.trace(&acc, &frame, &cam, &settings).expect("trace");
                let got = r.hits_row_major();
                let tl = tally(&frame, &rays, &got, &want);
                assert_eq!(tl.disagreements(), 0, "{} frame {f} {mode:?}", p.name());
                total[mi].merge(&tl);
                // Plus the mode's own entry point on the same rays.
                let got2 = trace_all(&acc, &frame, &rays, mode);
                let tl2 = tally(&frame, &rays, &got2, &want);
                assert_eq!(
                    tl2.disagreements(),
                    0,
                    "{} frame {f} {mode:?} direct",
                    p.name()
                );
            }
        }
        for (mi, mode) in MODES.into_iter().enumerate() {
            assert_clean(&format!("{} {mode:?}", p.name()), &total[mi]);
            assert!(total[mi].agree > total[mi].rays / 4, "scene mostly missed");
        }
    }
}

/// A 4K-triangle marbles frame at t = 0.3.
fn marbles_frame(seed: u64) -> Frame {
    let scene = Procedural::Marbles.build(4_000, seed).expect("scene");
    let mut frame = scene.frame();
    scene.evaluate(0.3, &mut frame);
    frame
}

#[test]
fn random_rays_inside_and_outside() {
    let frame = marbles_frame(3);
    let b = frame.bounds();
    let mut rng = Rng::new(5);
    let rays: Vec<Ray> = (0..3000)
        .map(|_| {
            let o = Vec3A::new(
                rng.range(b.min.x, b.max.x),
                rng.range(b.min.y, b.max.y),
                rng.range(b.min.z, b.max.z),
            );
            let o = if rng.f32() < 0.5 {
                o
            } else {
                b.center() + (o - b.center()) * 3.0
            };
            Ray::new(o, rng.unit_vec())
        })
        .collect();
    check_modes("random rays", &frame, &rays);
}

#[test]
fn eye_inside_root_box_frustum() {
    let scene = Procedural::Twister.build(3_000, 1).expect("scene");
    let mut frame = scene.frame();
    scene.evaluate(0.5, &mut frame);
    let b = frame.bounds();
    let eye = b.center() + b.extent() * Vec3A::new(0.1, 0.05, -0.1);
    for target in [
        Vec3A::X,
        -Vec3A::X,
        Vec3A::Y,
        -Vec3A::Z,
        Vec3A::new(1.0, -1.0, 0.5),
    ] {
        let cam = dynray::Camera {
            eye,
            target: eye + target,
            up: if target.y.abs() > 0.5 {
                Vec3A::Z
            } else {
                Vec3A::Y
            },
            vfov_deg: 90.0,
            ortho: None,
        };
        let basis = cam.basis(40, 40);
        let rays: Vec<Ray> = (0..40)
            .flat_map(|y| (0..40).map(move |x| (x, y)))
            .map(|(x, y)| Ray::new(eye, basis.dir(x, y)))
            .collect();
        check_modes(&format!("eye inside towards {target}"), &frame, &rays);
    }
}

#[test]
fn triangles_in_split_planes_and_axis_parallel_rays() {
    let frame = planar_scene(8, 4, Vec3A::ZERO);
    let acc = build(&frame, KdMode::Single);
    // The SAH must have split at the planes holding the triangles.
    let in_plane = acc
        .tree
        .nodes()
        .iter()
        .filter(|n| !n.is_leaf() && (n.split() * 2.0).fract() == 0.0)
        .count();
    assert!(in_plane > 0, "no split at a triangle plane");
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
    // Axis-parallel rays through exact grid vertices and edges (shared by several triangles).
    for i in 0..=8 {
        for j in 0..=8 {
            let (x, y) = (i as f32 * 0.5, j as f32 * 0.5);
            rays.push(Ray::new(Vec3A::new(x, y, 10.0), Vec3A::NEG_Z));
            rays.push(Ray::new(Vec3A::new(x, y, -10.0), Vec3A::Z));
            rays.push(Ray::new(Vec3A::new(-10.0, x, y), Vec3A::X));
        }
    }
    check_modes("planar", &frame, &rays);
    // Common-origin tiles looking along the axes.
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
        check_modes(&format!("planar tile {d}"), &frame, &rays);
    }
}

#[test]
fn rays_lying_in_split_planes() {
    let scene = Procedural::Wave.build(2_000, 1).expect("scene");
    let mut frame = scene.frame();
    scene.evaluate(0.2, &mut frame);
    let acc = build(&frame, KdMode::Single);
    let b = acc.tree.bounds();
    let mut rng = Rng::new(2);
    let mut rays = Vec::new();
    let splits: Vec<_> = acc
        .tree
        .nodes()
        .iter()
        .filter(|n| !n.is_leaf())
        .take(64)
        .copied()
        .collect();
    assert!(!splits.is_empty());
    for n in &splits {
        let a = n.axis();
        for _ in 0..16 {
            let mut o = Vec3A::new(
                rng.range(b.min.x, b.max.x),
                rng.range(b.min.y, b.max.y),
                rng.range(b.min.z, b.max.z),
            );
            o = b.center() + (o - b.center()) * 1.5;
            o[a] = n.split();
            let mut d = rng.unit_vec();
            d[a] = if rng.f32() < 0.5 { 0.0 } else { -0.0 };
            if d.length() < 1e-3 {
                continue;
            }
            rays.push(Ray::new(o, d));
            // Origin on the plane, leaving it.
            let mut d2 = d;
            d2[a] = 0.5;
            rays.push(Ray::new(o, d2));
        }
    }
    check_modes("in split plane", &frame, &rays);
}

#[test]
fn far_from_origin() {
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
            for j in (0..=n).step_by(2) {
                let target = off + Vec3A::new(i as f32, j as f32, 0.0);
                rays.push(Ray::new(eye, target - eye));
            }
        }
        let want = reference_hits(&frame, &rays);
        let hits = want.iter().filter(|h| h.is_some()).count();
        for mode in MODES {
            let acc = build(&frame, mode);
            let got = trace_all(&acc, &frame, &rays, mode);
            let tl = tally(&frame, &rays, &got, &want);
            eprintln!("far {off} {mode:?}: {tl:?}");
            assert_eq!(tl.disagreements(), 0);
            // No cracks: every ray aimed at a vertex of the grid hits something.
            let ours = got.iter().filter(|h| h.is_some()).count();
            assert_eq!(ours, rays.len(), "crack at {off}, reference hits {hits}");
        }
    }
}

#[test]
fn degenerate_nan_empty_and_single() {
    // Degenerate (collinear, repeated vertex) and needle triangles, plus non-finite vertices.
    let (frame, rays) = common::degenerate_case();
    check_modes("degenerate", &frame, &rays);
    let needle = [Ray::new(Vec3A::new(0.5, 5e-8, 2.0), Vec3A::NEG_Z)];
    check_modes("needle", &frame, &needle);

    // Empty scene and one triangle.
    let empty = Frame::from_triangles(Vec::new(), Vec::new()).unwrap();
    for mode in MODES {
        let acc = build(&empty, mode);
        let r = [Ray::new(Vec3A::ZERO, Vec3A::X)];
        assert!(trace_all(&acc, &empty, &r, mode)[0].is_none());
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
    check_modes("one triangle", &one, &rays);
    // Invalid rays never hit.
    let acc = build(&one, KdMode::Single);
    let mut s = Counters::default();
    for r in [
        Ray::new(Vec3A::new(0.0, 0.0, 3.0), Vec3A::ZERO),
        Ray::new(Vec3A::new(f32::NAN, 0.0, 3.0), Vec3A::NEG_Z),
        Ray::new(
            Vec3A::new(0.0, 0.0, 3.0),
            Vec3A::new(0.0, f32::INFINITY, -1.0),
        ),
    ] {
        assert!(acc.intersect(&one, &r, &mut s).is_none());
    }
}

#[test]
fn mixed_sign_packets_match_single_rays() {
    let scene = Procedural::Explode.build(3_000, 4).expect("scene");
    let mut frame = scene.frame();
    scene.evaluate(0.4, &mut frame);
    let single = build(&frame, KdMode::Single);
    let packet = build(&frame, KdMode::Packet);
    let c = frame.bounds().center();
    let mut rng = Rng::new(8);
    let mut s = Counters::default();
    let mut mixed = 0;
    for _ in 0..500 {
        let o = c + rng.unit_vec() * 3.0;
        let base = (c - o).normalize();
        // Lanes around the base direction, one flipped on a random axis.
        let mut rays = [Ray::new(o, base); 4];
        for (l, r) in rays.iter_mut().enumerate() {
            r.dir = (base + rng.unit_vec() * 0.3).normalize();
            if l == 3 {
                let k = rng.below(3) as usize;
                r.dir[k] = -r.dir[k];
            }
        }
        let r4 = Ray4::from_rays(&rays);
        let got = packet.intersect4(&frame, &r4, &mut s);
        let signs = |r: &Ray| (r.dir.cmplt(Vec3A::ZERO)).bitmask();
        if rays.iter().any(|r| signs(r) != signs(&rays[0])) {
            mixed += 1;
        }
        for l in 0..4 {
            let want = single.intersect(&frame, &rays[l], &mut s);
            assert_eq!(got[l], want, "lane {l} of {rays:?}");
        }
    }
    assert!(mixed > 100);
    // A tile straddling an axis plane, against the reference.
    let o = c + Vec3A::new(0.0, 0.0, 4.0);
    let rays: Vec<Ray> = (0..40 * 40)
        .map(|i| {
            let (x, y) = ((i % 40) as f32 / 39.0 - 0.5, (i / 40) as f32 / 39.0 - 0.5);
            Ray::new(o, Vec3A::new(x, y, -1.0))
        })
        .collect();
    check_modes("mixed signs", &frame, &rays);
}

#[test]
fn box_primitives_and_box_clipping() {
    let mut rng = Rng::new(12);
    let boxes: Vec<Aabb> = (0..3000)
        .map(|i| {
            let p = Vec3A::new(
                rng.range(0.0, 10.0),
                rng.range(0.0, 10.0),
                rng.range(0.0, 10.0),
            );
            let e = Vec3A::new(
                rng.range(0.0, 1.0),
                rng.range(0.0, 1.0),
                rng.range(0.0, 0.5),
            );
            let e = if i % 10 == 0 {
                e * Vec3A::new(1.0, 1.0, 0.0)
            } else {
                e
            };
            Aabb::new(p, p + e)
        })
        .chain([Aabb::new(Vec3A::splat(f32::NAN), Vec3A::ONE)])
        .collect();
    let mut tree = KdTree::new();
    let st = tree
        .rebuild(&BoxPrims(&boxes), &KdParams::default())
        .expect("build");
    tree.validate(&BoxPrims(&boxes)).expect("validate");
    assert!(st.leaves > 10 && st.depth > 4, "{st:?}");
    // Triangle boxes only (the fast preset).
    let scene = Procedural::Twister.build(3_000, 2).expect("scene");
    let mut frame = scene.frame();
    scene.evaluate(0.7, &mut frame);
    let mut acc = KdTreeAccel {
        params: KdParams::fast(),
        box_clipping: true,
        ..KdTreeAccel::new(KdMode::Frustum)
    };
    acc.update(&frame).expect("build");
    acc.tree
        .validate(&TriangleBoxPrims(&frame))
        .expect("validate boxes");
    acc.tree
        .validate(&TrianglePrims(&frame))
        .expect("validate clipped");
    let cam = scene.camera().at(0.7);
    let basis = cam.basis(40, 40);
    let rays: Vec<Ray> = (0..1600)
        .map(|i| Ray::new(basis.eye, basis.dir(i % 40, i / 40)))
        .collect();
    let want = reference_hits(&frame, &rays);
    let got = trace_all(&acc, &frame, &rays, KdMode::Frustum);
    assert_clean("box clipping", &tally(&frame, &rays, &got, &want));
}

#[test]
fn deterministic_across_threads_and_buffers_reused() {
    let scene = Procedural::Marbles.build(20_000, 6).expect("scene");
    let mut frame = scene.frame();
    scene.evaluate(0.1, &mut frame);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    let p = KdParams {
        parallel_min: 512,
        ..KdParams::default()
    };
    let mut a = KdTree::new();
    one.install(|| a.rebuild(&TrianglePrims(&frame), &p))
        .expect("build");
    let mut b = KdTree::new();
    b.rebuild(&TrianglePrims(&frame), &p).expect("build");
    assert_eq!(a.nodes(), b.nodes());
    assert_eq!(a.refs(), b.refs());
    b.validate(&TrianglePrims(&frame)).expect("validate");
    // Rebuilding the same frame does not grow the buffers.
    let mem = b.memory_bytes();
    for _ in 0..3 {
        b.rebuild(&TrianglePrims(&frame), &p).expect("build");
        assert_eq!(b.memory_bytes(), mem);
    }
    // Depth limit 8 + 1.3 log2 N.
    assert!(b.depth() <= KdParams::default().max_depth(frame.len()));
}

#[test]
fn bad_params_are_errors() {
    let frame = planar_scene(2, 1, Vec3A::ZERO);
    let mut t = KdTree::new();
    let bad = KdParams {
        k_i: f32::NAN,
        ..KdParams::default()
    };
    assert!(t.rebuild(&TrianglePrims(&frame), &bad).is_err());
}

/// The 4×4 wide-packet paths (`trace_tile` of the packet and frustum modes) on tiles whose sides
/// are not multiples of 4, with an incomplete last row, a non-finite direction, and wide fans of
/// directions from inside and outside the scene so that blocks mix direction signs. Hits must
/// agree with the reference and equal the single-ray path's.
#[test]
fn wide_packets_odd_tiles_and_mixed_signs() {
    let frame = marbles_frame(5);
    let b = frame.bounds();
    let mut rng = Rng::new(17);
    let inside = b.center() + b.extent() * Vec3A::new(0.05, -0.1, 0.02);
    let outside = b.center() - b.extent() * Vec3A::new(0.3, -0.2, 1.5);
    let accs: Vec<KdTreeAccel> = [KdMode::Single, KdMode::Packet, KdMode::Frustum]
        .into_iter()
        .map(|m| build(&frame, m))
        .collect();
    let mut equal_to_single = 0usize;
    let mut total = 0usize;
    for (case, (origin, w, h, extra)) in [
        (inside, 37u32, 23u32, 5usize),
        (outside, 13, 9, 0),
        (inside, 1, 7, 0),
        (outside, 64, 64, 3),
        (inside, 5, 1, 2),
    ]
    .into_iter()
    .enumerate()
    {
        // A fan over most of the sphere of directions (all sign combinations appear, with
        // exact zero components on the axes).
        let mut dirs: Vec<Vec3A> = (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .map(|(x, y)| {
                let u = (x as f32 + 0.5) / w as f32 * 2.0 - 1.0;
                let v = (y as f32 + 0.5) / h as f32 * 2.0 - 1.0;
                let z = if case % 2 == 0 { 1.0 - u.abs() } else { 0.8 };
                Vec3A::new(u * 2.0, v * 1.5, z)
            })
            .collect();
        dirs.extend(
            (0..extra).map(|_| Vec3A::new(rng.f32() - 0.5, rng.f32() - 0.5, rng.f32() - 0.5)),
        );
        if case == 3 {
            dirs[5] = Vec3A::new(f32::NAN, 1.0, 0.0);
            dirs[70] = Vec3A::new(0.0, 0.0, 1.0);
            dirs[71] = Vec3A::new(0.0, -0.0, -1.0);
        }
        let tile = TileRays {
            origin,
            dirs: &dirs,
            width: w,
            t_max: f32::INFINITY,
        };
        let rays: Vec<Ray> = (0..dirs.len()).map(|i| tile.ray(i)).collect();
        let want = reference_hits(&frame, &rays);
        let mut outs = Vec::new();
        for acc in &accs {
            let mut out = vec![None; dirs.len()];
            acc.trace_tile(&frame, &tile, &mut out, &mut Counters::default());
            assert_clean(
                &format!("case {case} {}", acc.name()),
                &tally(&frame, &rays, &out, &want),
            );
            outs.push(out);
        }
        for out in &outs[1..] {
            total += out.len();
            equal_to_single += out
                .iter()
                .zip(&outs[0])
                .filter(|(a, b)| a.map(|h| (h.t, h.tri)) == b.map(|h| (h.t, h.tri)))
                .count();
        }
    }
    eprintln!("wide packets equal to single rays: {equal_to_single} / {total}");
    assert_eq!(equal_to_single, total);
}
