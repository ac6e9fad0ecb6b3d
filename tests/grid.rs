//! The per-frame grid against the f64 reference: every pixel of procedural animations with DDA
//! and CGT at every packet size, the hard cases of docs/algorithms.md §7.4 (H4–H8, H10), rebuild
//! equivalence, buffer reuse and thread independence.

mod common;
use common::{reference_hits, tally};

use dynray::glam::Vec3A;
use dynray::procedural::{Procedural, Rng};
use dynray::verify::{compare, Tally};
use dynray::Ray4;
use dynray::{Accel, AccelKind, Grid, GridConfig, GridScratch, TileRays, Traversal};
use dynray::{Camera, Frame};
use dynray::{Hit, Ray};

const PACKETS: [u32; 4] = [2, 4, 8, 16];

fn variants() -> Vec<Grid> {
    let mut v = vec![Grid::dda()];
    for p in PACKETS {
        v.push(Grid::cgt(p).unwrap());
    }
    let mut nocull = Grid::cgt(4).unwrap();
    nocull
        .set_config(GridConfig {
            frustum_cull: false,
            ..*nocull.config()
        })
        .unwrap();
    v.push(nocull);
    let mut nomb = Grid::cgt(8).unwrap();
    nomb.set_config(GridConfig {
        mailbox: false,
        ..*nomb.config()
    })
    .unwrap();
    v.push(nomb);
    v
}

/// Camera rays of a `w × h` image, row-major.
fn camera_rays(cam: &Camera, w: u32, h: u32) -> (Vec3A, Vec<Vec3A>) {
    let rays = common::camera_rays(cam, w, h);
    (cam.basis(w, h).eye, rays.iter().map(|r| r.dir).collect())
}

/// Traces a full image through `grid` as tiles of `tile × tile` rays.
fn trace_image(
    grid: &Grid,
    frame: &Frame,
    eye: Vec3A,
    dirs: &[Vec3A],
    w: u32,
    tile: u32,
) -> Vec<Option<Hit>> {
    let h = dirs.len() as u32 / w;
    let mut out = vec![None; dirs.len()];
    let mut s = GridScratch::default();
    let mut td = Vec::new();
    let mut th = Vec::new();
    for ty in (0..h).step_by(tile as usize) {
        for tx in (0..w).step_by(tile as usize) {
            let tw = tile.min(w - tx);
            let tht = tile.min(h - ty);
            td.clear();
            for y in ty..ty + tht {
                for x in tx..tx + tw {
                    td.push(dirs[(y * w + x) as usize]);
                }
            }
            th.clear();
            th.resize(td.len(), None);
            let t = TileRays {
                origin: eye,
                dirs: &td,
                width: tw,
                t_max: f32::INFINITY,
            };
            grid.trace_tile(frame, &t, &mut th, &mut s);
            for y in 0..tht {
                for x in 0..tw {
                    out[((ty + y) * w + tx + x) as usize] = th[(y * tw + x) as usize];
                }
            }
        }
    }
    out
}

/// Checks every variant on one frame and image; returns the merged tally.
fn check_frame(frame: &Frame, eye: Vec3A, dirs: &[Vec3A], w: u32, what: &str) -> Tally {
    let rays: Vec<Ray> = dirs.iter().map(|&d| Ray::new(eye, d)).collect();
    let want = reference_hits(frame, &rays);
    let mut all = Tally::default();
    for mut g in variants() {
        g.update(frame).unwrap();
        // Tile edges that are not multiples of the packet size exercise partial packets.
        let got = trace_image(&g, frame, eye, dirs, w, 24);
        let t = tally(frame, &rays, &got, &want);
        assert_eq!(t.disagreements(), 0, "{what} {}: {t}", g.name());
        // Single rays agree with the tile path.
        let mut s = GridScratch::default();
        for i in (0..rays.len()).step_by(7) {
            let h = g.intersect(frame, &rays[i], &mut s);
            let (v, _) = compare(frame, &rays[i], h.as_ref(), want[i].as_ref());
            assert!(
                !v.is_disagreement(),
                "{what} {} single ray {i}: {v:?}",
                g.name()
            );
        }
        all.merge(&t);
    }
    all
}

fn assert_few_edge(t: &Tally, what: &str) {
    eprintln!("{what}: {t}");
    assert!(
        t.edge_ambiguous * 200 <= t.rays,
        "{what}: too many edge-ambiguous: {t}"
    );
}

#[test]
fn procedural_animations_match_reference() {
    for p in Procedural::ALL {
        let scene = p.build(3_000, 11).unwrap();
        let mut frame = scene.frame();
        let mut total = Tally::default();
        let frames = 5;
        for f in 0..frames {
            let t = scene.time_range().0
                + (scene.time_range().1 - scene.time_range().0) * f as f32 / (frames - 1) as f32;
            scene.evaluate(t, &mut frame);
            let cam = scene.camera().at(t);
            let (eye, dirs) = camera_rays(&cam, 48, 48);
            total.merge(&check_frame(&frame, eye, &dirs, 48, p.name()));
            if f == 2 {
                // Camera inside the scene: at the centre of the bounds, looking around.
                let b = frame.bounds();
                for look in [Vec3A::X, Vec3A::NEG_Y, Vec3A::new(-0.3, 0.2, -1.0)] {
                    let c = b.center();
                    let cam = Camera {
                        eye: c,
                        target: c + look,
                        up: if look.y.abs() > 0.9 {
                            Vec3A::Z
                        } else {
                            Vec3A::Y
                        },
                        vfov_deg: 70.0,
                        ortho: None,
                    };
                    let (eye, dirs) = camera_rays(&cam, 32, 32);
                    total.merge(&check_frame(
                        &frame,
                        eye,
                        &dirs,
                        32,
                        &format!("{} inside", p.name()),
                    ));
                }
            }
        }
        assert!(
            total.agree > total.rays / 4,
            "{}: too few hits to mean anything: {total}",
            p.name()
        );
        assert_few_edge(&total, p.name());
    }
}

fn quad_grid(n: usize, offset: Vec3A) -> Frame {
    // (n+1)^2 vertices on integer positions in the z = 0 plane, two triangles per quad.
    let mut pos = Vec::new();
    for y in 0..=n {
        for x in 0..=n {
            pos.push(Vec3A::new(x as f32, y as f32, 0.0) + offset);
        }
    }
    let mut tris = Vec::new();
    let w = n as u32 + 1;
    for y in 0..n as u32 {
        for x in 0..n as u32 {
            let a = y * w + x;
            tris.push([a, a + 1, a + w + 1]);
            tris.push([a, a + w + 1, a + w]);
        }
    }
    Frame::from_triangles(pos, tris).unwrap()
}

/// Rays from above to every grid vertex and quad centre, plus oblique ones.
fn rays_onto(frame: &Frame, n: usize, offset: Vec3A, rng: &mut Rng) -> Vec<Ray> {
    let _ = frame;
    let eye = offset + Vec3A::new(n as f32 * 0.37, n as f32 * 0.61, 10.0);
    let mut rays = Vec::new();
    for y in 0..=n {
        for x in 0..=n {
            for (dx, dy) in [(0.0, 0.0), (0.5, 0.5), (0.25, 0.0)] {
                if (x == n && dx > 0.0) || (y == n && dy > 0.0) {
                    continue;
                }
                let p = offset + Vec3A::new(x as f32 + dx, y as f32 + dy, 0.0);
                rays.push(Ray::new(eye, p - eye));
                let _ = rng;
            }
        }
    }
    rays
}

fn check_rays_all(frame: &Frame, rays: &[Ray], what: &str) -> Tally {
    let want = reference_hits(frame, rays);
    let mut all = Tally::default();
    for mut g in variants() {
        g.update(frame).unwrap();
        let mut s = GridScratch::default();
        let got: Vec<_> = rays.iter().map(|r| g.intersect(frame, r, &mut s)).collect();
        let t = tally(frame, rays, &got, &want);
        assert_eq!(t.disagreements(), 0, "{what} {} (dda): {t}", g.name());
        all.merge(&t);
        // As 4-ray packets too.
        let mut got4 = vec![None; rays.len()];
        for (i, c) in rays.chunks(4).enumerate() {
            let mut lanes = [Ray::new(Vec3A::ZERO, Vec3A::ZERO); 4];
            lanes[..c.len()].copy_from_slice(c);
            let h = g.intersect4(frame, &Ray4::from_rays(&lanes), &mut s);
            got4[i * 4..i * 4 + c.len()].copy_from_slice(&h[..c.len()]);
        }
        let t = tally(frame, rays, &got4, &want);
        assert_eq!(
            t.disagreements(),
            0,
            "{what} {} (intersect4): {t}",
            g.name()
        );
    }
    all
}

#[test]
fn far_from_origin_and_flat() {
    let mut rng = Rng::new(5);
    for offset in [
        Vec3A::ZERO,
        Vec3A::new(1e6, 1e6, 0.0),
        Vec3A::new(1e7, 0.0, 0.0),
    ] {
        let n = 24;
        let frame = quad_grid(n, offset);
        let rays = rays_onto(&frame, n, offset, &mut rng);
        let t = check_rays_all(&frame, &rays, &format!("quads at {offset}"));
        // Every ray aims inside the sheet (flat in z): it must hit.
        assert_eq!(t.agree + t.ties + t.edge_ambiguous, t.rays, "{t}");
        let mut g = Grid::dda();
        g.update(&frame).unwrap();
        assert_eq!(g.resolution()[2], 1, "flat axis gets one cell");
        // No cracks: the same hits as f32 brute force with the same kernel, ray by ray (rays at
        // the sheet's outer edge may miss in both by the f32 rounding of their directions).
        let mut s = GridScratch::default();
        let brute = dynray::BruteF32::default();
        let mut c = Default::default();
        let mut hits = 0;
        for r in &rays {
            let h = g.intersect(&frame, r, &mut s);
            assert_eq!(h, brute.intersect(&frame, r, &mut c), "{r:?} at {offset}");
            hits += h.is_some() as usize;
        }
        assert!(
            hits + 8 >= rays.len(),
            "{hits} of {} at {offset}",
            rays.len()
        );
    }
}

#[test]
fn triangles_on_cell_boundaries_and_axis_parallel_rays() {
    // Box [0,8]^3 with axis-aligned quads on every integer plane x = i; forced 8^3 cells puts
    // each quad exactly on a cell boundary.
    let mut pos = Vec::new();
    let mut tris = Vec::new();
    for axis in 0..3 {
        for i in 0..=8 {
            let b = pos.len() as u32;
            for (p, q) in [(0.5, 0.5), (7.5, 0.5), (7.5, 7.5), (0.5, 7.5)] {
                let mut v = [0.0f32; 3];
                v[axis] = i as f32;
                v[(axis + 1) % 3] = p;
                v[(axis + 2) % 3] = q;
                pos.push(Vec3A::from_array(v));
            }
            tris.push([b, b + 1, b + 2]);
            tris.push([b, b + 2, b + 3]);
        }
    }
    // Corner markers fix the bounds at [0,8]^3.
    let b = pos.len() as u32;
    pos.extend([
        Vec3A::ZERO,
        Vec3A::new(0.01, 0.0, 0.0),
        Vec3A::new(0.0, 0.01, 0.0),
        Vec3A::splat(8.0),
    ]);
    tris.push([b, b + 1, b + 2]);
    tris.push([b + 3, b + 3, b + 3]);
    let frame = Frame::from_triangles(pos, tris).unwrap();
    let mut rays = Vec::new();
    let mut rng = Rng::new(9);
    for _ in 0..600 {
        // Origins on cell planes (k + 0.5 is a cell plane of the 16- and 8-cell axes below,
        // but no triangle's plane: origins on a triangle are the kernel's t = 0 case, not the
        // grid's), directions with zero components (parallel to grid planes) and oblique ones.
        let o = Vec3A::new(
            (rng.f32() * 8.0).floor() + 0.5,
            rng.f32() * 8.0,
            (rng.f32() * 8.0).floor() + 0.5,
        );
        let mut d = Vec3A::new(rng.f32() - 0.5, rng.f32() - 0.5, rng.f32() - 0.5);
        match rng.next_u64() % 4 {
            0 => d.y = 0.0,
            1 => {
                d.x = 0.0;
                d.z = -0.0;
            }
            2 => d = Vec3A::new(if d.x < 0.0 { -1.0 } else { 1.0 }, 0.0, 0.0),
            _ => {}
        }
        rays.push(Ray::new(o, d));
        // From outside, hitting the boundary planes from both sides.
        let o2 = Vec3A::new(-3.0, 0.7 + rng.f32() * 6.0, 0.7 + rng.f32() * 6.0);
        rays.push(Ray::new(o2, Vec3A::new(1.0, 0.0, 0.0)));
        rays.push(Ray::new(
            o2 + Vec3A::new(14.0, 0.0, 0.0),
            Vec3A::new(-1.0, 0.0, 0.0),
        ));
    }
    for fixed in [Some([16, 16, 16]), Some([8, 4, 16]), None] {
        let mut g = Grid::dda();
        g.set_config(GridConfig {
            fixed_res: fixed,
            ..*g.config()
        })
        .unwrap();
        g.update(&frame).unwrap();
        if let Some(f) = fixed {
            assert_eq!(g.resolution(), f);
            // The quad at x = 4 lies on a boundary: it is in the cells on both sides.
            let quad_x4 = 4 * 2;
            let lo = g.cell([f[0] / 2 - 1, f[1] / 2, f[2] / 2]);
            let hi = g.cell([f[0] / 2, f[1] / 2, f[2] / 2]);
            assert!(lo.contains(&quad_x4) && hi.contains(&quad_x4));
        }
        let want = reference_hits(&frame, &rays);
        let mut s = GridScratch::default();
        let got: Vec<_> = rays
            .iter()
            .map(|r| g.intersect(&frame, r, &mut s))
            .collect();
        let t = tally(&frame, &rays, &got, &want);
        assert_eq!(t.disagreements(), 0, "{fixed:?}: {t}");
        assert!(t.agree > rays.len() as u64 / 2, "{t}");
    }
    check_rays_all(&frame, &rays, "boundary planes");
}

#[test]
fn mixed_sign_packets_match_per_ray() {
    let scene = Procedural::Marbles.build(3_000, 3).unwrap();
    let mut frame = scene.frame();
    scene.evaluate(0.5, &mut frame);
    let b = frame.bounds();
    let c = b.center();
    let mut rng = Rng::new(1);
    for case in 0..3 {
        // 16x16 rays from the centre: a 150° field of view straddles two axes (mixed signs
        // within packets); case 2: random directions (no common sign on any axis).
        let cam = Camera {
            eye: c,
            target: c + if case == 0 {
                Vec3A::Z
            } else {
                Vec3A::new(1.0, -0.2, 0.1)
            },
            up: Vec3A::Y,
            vfov_deg: 150.0,
            ortho: None,
        };
        let (eye, mut dirs) = camera_rays(&cam, 32, 32);
        if case == 2 {
            for d in dirs.iter_mut() {
                *d = Vec3A::new(rng.f32() - 0.5, rng.f32() - 0.5, rng.f32() - 0.5);
            }
        }
        // One ray with the opposite d_K in an otherwise coherent packet.
        dirs[5] = -dirs[5];
        let rays: Vec<Ray> = dirs.iter().map(|&d| Ray::new(eye, d)).collect();
        let want = reference_hits(&frame, &rays);
        let mut dda = Grid::dda();
        dda.update(&frame).unwrap();
        let mut s = GridScratch::default();
        let per_ray: Vec<_> = rays
            .iter()
            .map(|r| dda.intersect(&frame, r, &mut s))
            .collect();
        for p in PACKETS {
            let mut g = Grid::cgt(p).unwrap();
            g.update(&frame).unwrap();
            let got = trace_image(&g, &frame, eye, &dirs, 32, 16);
            let t = tally(&frame, &rays, &got, &want);
            assert_eq!(t.disagreements(), 0, "case {case} cgt{p}: {t}");
            assert_eq!(
                got, per_ray,
                "case {case} cgt{p}: packet result differs from per-ray DDA"
            );
        }
    }
}

#[test]
fn empty_nan_and_degenerate_scenes() {
    let mut g = Grid::cgt(4).unwrap();
    let mut s = GridScratch::default();
    // Empty.
    let empty = Frame::from_triangles(vec![], vec![]).unwrap();
    g.update(&empty).unwrap();
    assert_eq!(g.resolution(), [0, 0, 0]);
    let r = Ray::new(Vec3A::ZERO, Vec3A::Z);
    assert_eq!(g.intersect(&empty, &r, &mut s), None);
    let mut out = [None; 4];
    let dirs = [Vec3A::Z; 4];
    let tile = TileRays {
        origin: Vec3A::ZERO,
        dirs: &dirs,
        width: 2,
        t_max: f32::INFINITY,
    };
    g.trace_tile(&empty, &tile, &mut out, &mut s);
    assert_eq!(out, [None; 4]);

    // NaN and inf vertices: never inserted, never hit, the rest still hit.
    let mut frame = quad_grid(8, Vec3A::ZERO);
    frame.positions_mut()[10] = Vec3A::new(f32::NAN, 0.0, 0.0);
    frame.positions_mut()[20] = Vec3A::new(0.0, f32::INFINITY, 0.0);
    frame.positions_mut()[30] = Vec3A::new(0.0, 0.0, f32::NEG_INFINITY);
    g.update(&frame).unwrap();
    let res = g.resolution();
    assert!(
        res.iter().all(|&r| (1..=64).contains(&r)),
        "resolution poisoned: {res:?}"
    );
    let bad: Vec<u32> = (0..frame.len() as u32)
        .filter(|&i| frame.tri_bounds(i).is_none())
        .collect();
    assert!(!bad.is_empty());
    assert!(g.cell_triangles().iter().all(|t| !bad.contains(t)));
    let mut rng = Rng::new(2);
    let rays = rays_onto(&frame, 8, Vec3A::ZERO, &mut rng);
    let t = check_rays_all(&frame, &rays, "nan vertices");
    assert!(t.agree > rays.len() as u64 / 2, "{t}");
    for r in &rays {
        if let Some(h) = g.intersect(&frame, r, &mut s) {
            assert!(h.t.is_finite() && !bad.contains(&h.tri));
        }
    }

    // Only non-finite triangles: an empty grid.
    let all_nan = Frame::from_triangles(vec![Vec3A::NAN; 3], vec![[0, 1, 2]]).unwrap();
    g.update(&all_nan).unwrap();
    assert_eq!(g.intersect(&all_nan, &r, &mut s), None);

    // A single point (all extents zero): a degenerate triangle, left out, so an empty grid.
    let point = Frame::from_triangles(vec![Vec3A::ONE; 3], vec![[0, 1, 2]]).unwrap();
    g.update(&point).unwrap();
    assert_eq!(g.resolution(), [0, 0, 0]);
    assert_eq!(
        g.intersect(&point, &Ray::new(Vec3A::ZERO, Vec3A::ONE), &mut s),
        None
    );

    // Index out of range: a typed error when the frame is made (no grid sees it).
    assert!(Frame::from_triangles(vec![Vec3A::ONE; 3], vec![[0, 1, 3]]).is_err());

    // Invalid rays miss.
    g.update(&frame).unwrap();
    let nan_ray = Ray::new(Vec3A::new(f32::NAN, 0.0, 1.0), Vec3A::NEG_Z);
    assert_eq!(g.intersect(&frame, &nan_ray, &mut s), None);
    assert_eq!(
        g.intersect(&frame, &Ray::new(Vec3A::ONE, Vec3A::ZERO), &mut s),
        None
    );
}

#[test]
fn rebuild_equals_fresh_build_and_buffers_are_reused() {
    for exact in [false, true] {
        let scene = Procedural::Twister.build(20_000, 4).unwrap();
        let mut frame = scene.frame();
        let cfg = GridConfig {
            exact_overlap: exact,
            ..GridConfig::default()
        };
        let mut g = Grid::new(cfg);
        let mut caps = Vec::new();
        let times: Vec<f32> = (0..8).map(|i| scene.frame_time(i % 4)).collect();
        for (i, &t) in times.iter().enumerate() {
            scene.evaluate(t, &mut frame);
            g.update(&frame).unwrap();
            caps.push(g.capacity_bytes());
            let mut fresh = Grid::new(cfg);
            fresh.update(&frame).unwrap();
            assert_eq!(g.resolution(), fresh.resolution(), "frame {i}");
            assert_eq!(g.cell_starts(), fresh.cell_starts(), "frame {i}");
            assert_eq!(g.cell_triangles(), fresh.cell_triangles(), "frame {i}");
            // The build on one thread gives the same structure as on the default pool.
            if i == 3 {
                let one = rayon::ThreadPoolBuilder::new()
                    .num_threads(1)
                    .build()
                    .unwrap();
                let mut single = Grid::new(cfg);
                one.install(|| single.update(&frame)).unwrap();
                assert_eq!(g.cell_starts(), single.cell_starts());
                assert_eq!(g.cell_triangles(), single.cell_triangles());
                let three = rayon::ThreadPoolBuilder::new()
                    .num_threads(3)
                    .build()
                    .unwrap();
                let mut multi = Grid::new(cfg);
                three.install(|| multi.update(&frame)).unwrap();
                assert_eq!(g.cell_triangles(), multi.cell_triangles());
            }
        }
        // Frames 4..8 replay frames 0..4: no buffer may grow after the first pass, and the
        // same frame updated again does not grow either.
        assert!(
            caps[4..].iter().all(|&c| c <= caps[3]),
            "capacity grew: {caps:?}"
        );
        let c = g.capacity_bytes();
        for _ in 0..3 {
            g.update(&frame).unwrap();
        }
        assert_eq!(g.capacity_bytes(), c);
        // Cell lists ascend and every finite triangle is referenced.
        let starts = g.cell_starts();
        let ids = g.cell_triangles();
        for w in starts.windows(2) {
            assert!(ids[w[0] as usize..w[1] as usize]
                .windows(2)
                .all(|p| p[0] < p[1]));
        }
        let mut seen = vec![false; frame.len()];
        for &t in ids {
            seen[t as usize] = true;
        }
        assert!(
            seen.iter().all(|&s| s),
            "a triangle is missing from the grid"
        );
    }
}

#[test]
fn exact_overlap_agrees_and_stores_fewer_refs() {
    let scene = Procedural::Wave.build(4_000, 2).unwrap();
    let mut frame = scene.frame();
    scene.evaluate(0.7, &mut frame);
    let mut boxy = Grid::cgt(8).unwrap();
    let mut exact = Grid::new(GridConfig {
        exact_overlap: true,
        ..GridConfig::default()
    });
    let rb = boxy.update(&frame).unwrap();
    let re = exact.update(&frame).unwrap();
    eprintln!("refs: box {} exact {}", rb.refs, re.refs);
    assert!(re.refs < rb.refs && re.refs >= frame.len());
    let cam = scene.camera().at(0.7);
    let (eye, dirs) = camera_rays(&cam, 48, 48);
    let rays: Vec<Ray> = dirs.iter().map(|&d| Ray::new(eye, d)).collect();
    let want = reference_hits(&frame, &rays);
    for g in [&boxy, &exact] {
        let got = trace_image(g, &frame, eye, &dirs, 48, 16);
        let t = tally(&frame, &rays, &got, &want);
        assert_eq!(t.disagreements(), 0, "{}: {t}", g.name());
    }
}

#[test]
fn thread_count_does_not_change_hits() {
    let scene = Procedural::Explode.build(5_000, 8).unwrap();
    let mut frame = scene.frame();
    scene.evaluate(0.6, &mut frame);
    let cam = scene.camera().at(0.6);
    let settings = dynray::RenderSettings {
        width: 64,
        height: 48,
        tiles_per_thread: 3,
        aovs: Default::default(),
    };
    let mut results = Vec::new();
    for threads in [1, 2, 4] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let hits = pool.install(|| {
            let mut g = Grid::cgt(8).unwrap();
            g.update(&frame).unwrap();
            let mut r = dynray::Renderer::new();
            r.trace(&g, &frame, &cam, &settings).unwrap();
            r.hits_row_major()
        });
        results.push(hits);
    }
    assert_eq!(results[0], results[1]);
    assert_eq!(results[0], results[2]);
}

#[test]
fn grid_kinds_and_configs() {
    // The resolution formula itself: a unit test in src/accel/grid/build.rs.
    assert_eq!(AccelKind::parse("grid").unwrap(), AccelKind::Grid);
    assert_eq!(
        AccelKind::parse("grid-cgt").unwrap(),
        AccelKind::GridCgt(16)
    );
    assert_eq!(
        AccelKind::parse("grid-cgt8").unwrap(),
        AccelKind::GridCgt(8)
    );
    assert!(Grid::cgt(3).is_err());
    let mut g = Grid::dda();
    assert!(g
        .set_config(GridConfig {
            lambda: -1.0,
            ..GridConfig::default()
        })
        .is_err());
    assert!(g
        .set_config(GridConfig {
            traversal: Traversal::Cgt { packet: 5 },
            ..GridConfig::default()
        })
        .is_err());
}
