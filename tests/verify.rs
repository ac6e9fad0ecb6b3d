//! `verify::compare`: verdicts that cannot excuse an error. A ray through a crack that reports a
//! surface farther along is a leak, never "edge-ambiguous"; a flip between two triangles at a
//! shared edge at the same distance is edge-ambiguous; holes and false hits are told apart; the
//! Möller–Trumbore rows show their leaks; the bound itself is checked against the f32 kernel.

mod common;

use dynray::kernels::{intersect_f32, RayPre, RayPre64};
use dynray::kernels::{MollerTrumbore, WatertightNoFallback};
use dynray::verify::{check_rays, compare, kernel_bound, Verdict};
use dynray::Frame;
use dynray::{Accel, BruteF32, GridKernel, Kernel, ObvhsBvh, ObvhsMode, Reference};
use dynray::{Hit, Ray};
use glam::Vec3A;

fn hit(tri: u32, t: f32) -> Hit {
    Hit {
        t,
        tri,
        mesh: 0,
        u: 0.3,
        v: 0.3,
    }
}

/// Two triangles sharing the edge x = 0 (triangle 0 on x < 0, triangle 1 on x > 0) in the plane
/// z = 1, and a wall (triangles 2, 3) at z = 1.05.
fn crack_scene() -> Frame {
    let p = vec![
        Vec3A::new(0.0, -1.0, 1.0),
        Vec3A::new(0.0, 1.0, 1.0),
        Vec3A::new(-1.0, 0.0, 1.0),
        Vec3A::new(1.0, 0.0, 1.0),
        Vec3A::new(-5.0, -5.0, 1.05),
        Vec3A::new(5.0, -5.0, 1.05),
        Vec3A::new(5.0, 5.0, 1.05),
        Vec3A::new(-5.0, 5.0, 1.05),
    ];
    Frame::from_triangles(p, vec![[0, 1, 2], [0, 3, 1], [4, 5, 6], [4, 6, 7]]).unwrap()
}

#[test]
fn a_ray_through_a_crack_to_a_farther_surface_is_a_leak() {
    let frame = crack_scene();
    // Exactly through the shared edge: the reference hits triangle 0 or 1 at t = 1.
    let ray = Ray::new(Vec3A::new(0.0, 0.2, 0.0), Vec3A::new(0.0, 0.0, 1.0));
    let want = Reference.intersect64(&frame, &ray).map(|h| h.hit);
    let w = want.expect("reference hits the shared edge");
    assert!(w.tri <= 1 && (w.t - 1.0).abs() < 1e-6, "{w:?}");
    // A structure that lets the ray through the crack reports the wall, 5 % farther. The ray
    // grazes the edges of both near triangles, which the old check took as an excuse.
    let (v, rel) = compare(&frame, &ray, Some(&hit(2, 1.05)), want.as_ref());
    assert_eq!(v, Verdict::Leak, "rel {rel}");
    assert!(v.is_disagreement());
    // The same distance on the neighbour across the shared edge is a tie (f64 hits it too).
    let other = 1 - w.tri;
    let (v, _) = compare(&frame, &ray, Some(&hit(other, 1.0)), want.as_ref());
    assert_eq!(v, Verdict::Tie);
    // A surface in front that is not there is a leak too (closer beyond the bound).
    let (v, _) = compare(&frame, &ray, Some(&hit(2, 0.9)), want.as_ref());
    assert_eq!(v, Verdict::Leak);
}

#[test]
fn a_flip_at_a_shared_edge_within_the_bound_is_edge_ambiguous_and_a_t_error_is_not() {
    let frame = crack_scene();
    // One f32 ulp to the left of the shared edge: inside triangle 0 only, by less than δe.
    let x = -f32::from_bits(1);
    let ray = Ray::new(Vec3A::new(x, 0.2, 0.0), Vec3A::new(0.0, 0.0, 1.0));
    let want = Reference.intersect64(&frame, &ray).map(|h| h.hit);
    assert_eq!(want.map(|h| h.tri), Some(0));
    let (v, _) = compare(&frame, &ray, Some(&hit(1, 1.0)), want.as_ref());
    assert_eq!(v, Verdict::EdgeAmbiguous);
    // Far from the edge the neighbour at the same distance is a wrong triangle.
    let ray = Ray::new(Vec3A::new(-0.5, 0.2, 0.0), Vec3A::new(0.0, 0.0, 1.0));
    let want = Reference.intersect64(&frame, &ray).map(|h| h.hit);
    let (v, _) = compare(&frame, &ray, Some(&hit(1, 1.0)), want.as_ref());
    assert_eq!(v, Verdict::WrongTriangle);
    // The right triangle 1e-4 too far is a t error; 1 ulp off agrees.
    let (v, _) = compare(&frame, &ray, Some(&hit(0, 1.0001)), want.as_ref());
    assert_eq!(v, Verdict::TError);
    let (v, _) = compare(
        &frame,
        &ray,
        Some(&hit(0, f32::from_bits(1.0f32.to_bits() + 1))),
        want.as_ref(),
    );
    assert_eq!(v, Verdict::Agree);
}

#[test]
fn holes_and_false_hits_are_told_apart_from_silhouette_rounding() {
    let frame = crack_scene();
    let inside = Ray::new(Vec3A::new(-0.4, 0.1, 0.0), Vec3A::new(0.0, 0.0, 1.0));
    let want = Reference.intersect64(&frame, &inside).map(|h| h.hit);
    assert_eq!(
        compare(&frame, &inside, None, want.as_ref()).0,
        Verdict::Hole
    );
    // Outside the wall: a reported hit is a false hit.
    let outside = Ray::new(Vec3A::new(7.0, 0.0, 0.0), Vec3A::new(0.0, 0.0, 1.0));
    assert_eq!(Reference.intersect64(&frame, &outside).map(|h| h.hit), None);
    assert_eq!(
        compare(&frame, &outside, Some(&hit(2, 1.05)), None).0,
        Verdict::FalseHit
    );
    // On the wall's silhouette edge x = 5 (one ulp outside), a hit is rounding.
    let x = f32::from_bits(5.0f32.to_bits() + 1);
    let edge = Ray::new(Vec3A::new(x, 0.0, 0.0), Vec3A::new(0.0, 0.0, 1.0));
    assert_eq!(Reference.intersect64(&frame, &edge).map(|h| h.hit), None);
    assert_eq!(
        compare(&frame, &edge, Some(&hit(2, 1.05)), None).0,
        Verdict::EdgeAmbiguous
    );
}

/// Random rays at random triangles: the f32 kernel's t is always within the derived `δt` of the
/// exact one, and whenever its inside/outside decision differs from the exact one the ray is
/// within `δe` of an edge (the bound is sound), while `δt` stays tight (below 1e-4 relative at
/// these incidences, unlike a fixed tolerance it adapts to).
#[test]
fn the_derived_bound_covers_the_f32_kernel() {
    let mut rng = dynray::procedural::Rng::new(7);
    let mut f = || (rng.next_u64() >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0;
    let (mut flips, mut hits) = (0, 0);
    let mut rel = Vec::new();
    let mut worst = 0.0f64;
    for _ in 0..200_000 {
        let s = 10f32.powi((f() * 3.0) as i32);
        let v: [Vec3A; 3] =
            std::array::from_fn(|_| Vec3A::new(f() * s, f() * s, 3.0 * s + f() * s));
        let o = Vec3A::new(f(), f(), f()) * 0.1 * s;
        // Half the rays at a point of an edge, nudged by a few ulps: the flips live there.
        let target = if hits % 2 == 0 {
            v[0] * 0.5 + v[1] * 0.3 + v[2] * 0.2 + Vec3A::new(f(), f(), 0.0) * 0.2 * s
        } else {
            let w = 0.5 + 0.5 * f();
            v[0] * w + v[1] * (1.0 - w) + Vec3A::new(f(), f(), f()) * 1e-6 * s
        };
        let ray = Ray::new(o, target - o);
        let b = kernel_bound(&RayPre64::new(&ray), v[0], v[1], v[2]);
        let exact_in =
            (b.e.iter().all(|&e| e >= 0.0) || b.e.iter().all(|&e| e <= 0.0)) && b.t >= 0.0;
        let got = intersect_f32(&RayPre::new(&ray), v[0], v[1], v[2]);
        if got.is_some() != exact_in {
            flips += 1;
            assert!(b.grazes(), "flip outside the bound: {ray:?} {v:?} {b:?}");
        }
        if let Some(h) = got {
            hits += 1;
            assert!(
                (h.t as f64 - b.t).abs() <= b.delta_t,
                "t {} vs {} beyond δt {}",
                h.t,
                b.t,
                b.delta_t
            );
            rel.push(b.delta_t / b.t.abs());
            worst = worst.max((h.t as f64 - b.t).abs() / b.delta_t);
        }
    }
    assert!(hits > 50_000, "{hits}");
    rel.sort_by(f64::total_cmp);
    let (median, p90) = (rel[rel.len() / 2], rel[rel.len() * 9 / 10]);
    eprintln!("{hits} hits, {flips} f32/exact flips, δt/t median {median:.2e}, 90th pct {p90:.2e}, worst |t − t_exact| / δt {worst:.3}");
    assert!(flips > 100, "{flips}");
    assert!(
        median < 5e-6 && p90 < 2e-5,
        "median {median:e}, p90 {p90:e}"
    );
}

/// A fan of triangles around shared vertices and edges, a wall behind, and rays aimed exactly
/// at points of the shared edges: Möller–Trumbore lets some through to the wall (leaks), the
/// watertight kernel none.
fn fan_scene_and_edge_rays() -> (Frame, Vec<Ray>) {
    let n = 48u32;
    let mut p = vec![Vec3A::new(0.013, -0.021, 2.0)];
    for i in 0..n {
        let a = i as f32 / n as f32 * std::f32::consts::TAU;
        p.push(Vec3A::new(
            a.cos() * 1.3,
            a.sin() * 0.9,
            2.0 + 0.3 * (3.0 * a).sin(),
        ));
    }
    let mut tris: Vec<[u32; 3]> = (0..n).map(|i| [0, 1 + i, 1 + (i + 1) % n]).collect();
    let w = p.len() as u32;
    p.extend([
        Vec3A::new(-9.0, -9.0, 4.0),
        Vec3A::new(9.0, -9.0, 4.0),
        Vec3A::new(9.0, 9.0, 4.0),
        Vec3A::new(-9.0, 9.0, 4.0),
    ]);
    tris.extend([[w, w + 1, w + 2], [w, w + 2, w + 3]]);
    let mut rays = Vec::new();
    let origins = [
        Vec3A::new(0.31, 0.17, -1.0),
        Vec3A::new(-0.7, 0.4, -2.5),
        Vec3A::new(0.05, -0.9, -0.3),
    ];
    for i in 0..n {
        let (a, b) = (p[0], p[1 + i as usize]);
        for k in 1..200 {
            let s = k as f32 / 200.0;
            let target = a + (b - a) * s;
            for o in origins {
                rays.push(Ray::new(o, target - o));
            }
        }
    }
    (Frame::from_triangles(p, tris).unwrap(), rays)
}

#[test]
fn moller_trumbore_rows_show_their_leaks_and_the_watertight_ones_none() {
    let (frame, rays) = fan_scene_and_edge_rays();
    let exact = common::trace_single(&BruteF32::default(), &frame, &rays);
    let (t, _) = check_rays(&frame, &rays, &exact);
    assert_eq!(t.disagreements(), 0, "brute watertight: {t}");
    assert_eq!(t.leaks, 0);
    let mt = BruteF32 {
        kernel: Kernel::MollerTrumbore,
    };
    let (t, bad) = check_rays(&frame, &rays, &common::trace_single(&mt, &frame, &rays));
    assert!(t.leaks > 0, "brute-mt shows no leak: {t}");
    assert!(bad.iter().all(|(_, v)| *v != Verdict::EdgeAmbiguous));
    // The grid and the BVH with Möller–Trumbore leak alike; their exact versions do not.
    let mut g = GridKernel::<MollerTrumbore>::default();
    g.update(&frame).expect("grid");
    let (t, _) = check_rays(&frame, &rays, &common::trace_single(&g, &frame, &rays));
    assert!(t.leaks > 0, "grid-mt: {t}");
    let mut b = ObvhsBvh::<MollerTrumbore>::with_kernel(ObvhsMode::Rebuild);
    b.update(&frame).expect("bvh");
    let (t, _) = check_rays(&frame, &rays, &common::trace_single(&b, &frame, &rays));
    assert!(t.leaks > 0, "obvhs-mt: {t}");
    let mut b = ObvhsBvh::new(ObvhsMode::Rebuild);
    b.update(&frame).expect("bvh");
    let (t, _) = check_rays(&frame, &rays, &common::trace_single(&b, &frame, &rays));
    assert_eq!(t.disagreements(), 0, "obvhs: {t}");
    // Without the f64 fallback the grid stays a real code path (names differ, it traces).
    let mut g = GridKernel::<WatertightNoFallback>::default();
    g.update(&frame).expect("grid");
    assert_eq!(g.name(), "grid-nofallback");
    let hits = common::trace_single(&g, &frame, &rays);
    assert!(hits.iter().filter(|h| h.is_some()).count() > rays.len() / 2);
}

/// Issue #18's reproduction: horse frame 17 at 512², pixel (162, 180), Embree LOW
/// `rtcIntersect1` returns triangle 7636 at t = 3.39577 where the reference hits 8243 at
/// t = 3.31417. It must be a leak.
#[cfg(feature = "embree")]
#[test]
fn the_horse_crack_of_issue_18_is_a_leak() {
    use dynray::{EmbreeAccel, EmbreeBuild, EmbreePacket};
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/assets/seq_horse_gallop");
    if !path.exists() {
        eprintln!("skipped: {} not present", path.display());
        return;
    }
    let scene = dynray::io::load(&path, &Default::default())
        .expect("horse")
        .scene;
    let mut frame = scene.frame();
    scene.evaluate(scene.frame_time(17), &mut frame);
    let basis = scene.camera().at(frame.time()).basis(512, 512);
    let ray = Ray::new(basis.eye, basis.dir(162, 180));
    let want = Reference.intersect64(&frame, &ray).map(|h| h.hit);
    let mut e = EmbreeAccel::new(EmbreeBuild::Low, EmbreePacket::Single);
    e.update(&frame).expect("embree");
    let got = common::trace_single(&e, &frame, &[ray])[0];
    assert_eq!(want.map(|h| h.tri), Some(8243), "{want:?}");
    assert_eq!(got.map(|h| h.tri), Some(7636), "{got:?}");
    assert_eq!(
        compare(&frame, &ray, got.as_ref(), want.as_ref()).0,
        Verdict::Leak
    );
}

/// The `structures` fuzz finding (`fuzz/regressions/structures/brute-f32-t0-origin-on-triangle.bin`):
/// a ray that starts on a triangle, in its plane, so the exact `t` is `t_min = 0`.
fn origin_on_triangle() -> (Frame, Vec3A, Vec3A) {
    let p = vec![
        Vec3A::new(-8.0, -8.0, -8.0),
        Vec3A::new(-8.0, 7500.0, 7500.0),
        Vec3A::new(7500.0, -7.0, -7.0),
        // A wall farther along the ray.
        Vec3A::new(-100.0, -100.0, 50.0),
        Vec3A::new(100.0, -100.0, 50.0),
        Vec3A::new(0.0, 100.0, 50.0),
    ];
    let frame = Frame::from_triangles(p, vec![[0, 1, 2], [3, 4, 5]]).unwrap();
    (
        frame,
        Vec3A::new(-7.0, -7.0, -7.0),
        Vec3A::new(-7.0, -7.0, 7500.0),
    )
}

#[test]
fn a_hit_at_t_min_by_an_origin_on_the_triangle_is_edge_ambiguous_within_the_derived_bound() {
    let (frame, o, d) = origin_on_triangle();
    let ray = Ray::new(o, d);
    let [a, b, c] = frame.tri(0);
    let bound = kernel_bound(&RayPre64::new(&ray), a, b, c);
    // Exact t is 0 (the origin lies in the plane y = z); the bound is small but not zero.
    assert!(bound.t.abs() < 1e-12, "{bound:?}");
    assert!(bound.delta_t > 0.0 && bound.delta_t < 1e-5, "{bound:?}");
    assert!(bound.inside() && !bound.grazes(), "{bound:?}");
    assert!(bound.at_range_end(0.0, f64::INFINITY));
    // What the fuzz target saw: f32 brute force hits at t = 0, the reference cuts it off.
    let mut s = Default::default();
    let got = BruteF32::default().intersect(&frame, &ray, &mut s);
    let want = Reference.intersect64(&frame, &ray).map(|h| h.hit);
    assert_eq!(got.map(|h| (h.tri, h.t)), Some((0, 0.0)));
    assert_ne!(want.map(|h| h.tri), Some(0), "{want:?}");
    let (v, _) = compare(&frame, &ray, got.as_ref(), want.as_ref());
    assert_eq!(v, Verdict::EdgeAmbiguous, "got {got:?} want {want:?}");
    // The reverse flips are ambiguous too: a miss, or the wall behind, where the triangle is hit
    // at t_min.
    let at_zero = Some(hit(0, 0.0));
    assert_eq!(
        compare(&frame, &ray, None, at_zero.as_ref()).0,
        Verdict::EdgeAmbiguous
    );
    let wall = Reference
        .intersect64(&frame, &ray.with_range(1e-3, f32::INFINITY))
        .map(|h| h.hit);
    assert_eq!(wall.map(|h| h.tri), Some(1));
    let (v, _) = compare(&frame, &ray, wall.as_ref(), at_zero.as_ref());
    assert_eq!(v, Verdict::EdgeAmbiguous);
    // Off the plane by 0.5 (exact t ≈ −6.7e-5, far outside δt) the same claims are errors.
    let off = Ray::new(o + Vec3A::new(0.0, -0.5, 0.0), d);
    let want = Reference.intersect64(&frame, &off).map(|h| h.hit);
    assert_eq!(want.map(|h| h.tri), Some(1));
    let (v, _) = compare(&frame, &off, at_zero.as_ref(), want.as_ref());
    assert_eq!(v, Verdict::Leak);
    let (v, _) = compare(&frame, &off, at_zero.as_ref(), None);
    assert_eq!(v, Verdict::FalseHit);
}
