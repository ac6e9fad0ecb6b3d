//! Helpers shared by the integration tests.
#![allow(dead_code)]

pub mod placed;

use dynray::verify::{check_rays, Tally};
use dynray::{Aabb, Hit, Ray};
use dynray::{Accel, Ray4, Scratch, TileRays};
use dynray::{Aovs, RenderSettings, Renderer};
use dynray::{Camera, Frame, Scene};
use glam::Vec3A;

/// Camera rays of a `w × h` image, row-major.
pub fn camera_rays(camera: &Camera, w: u32, h: u32) -> Vec<Ray> {
    let b = camera.basis(w, h);
    (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .map(|(x, y)| Ray::new(b.origin(x, y), b.dir(x, y)))
        .collect()
}

/// Traces a `w × h` image through the tile renderer and checks every pixel against the
/// reference. Returns the tally; panics (test failure) with the first disagreements listed.
pub fn check_image<A: Accel>(accel: &A, frame: &Frame, camera: &Camera, w: u32, h: u32) -> Tally {
    let settings = RenderSettings {
        width: w,
        height: h,
        tiles_per_thread: 8,
        aovs: Aovs::default(),
    };
    let mut r = Renderer::<A>::new();
    r.trace(accel, frame, camera, &settings).expect("trace");
    let hits = r.hits_row_major();
    let rays = camera_rays(camera, w, h);
    let (tally, bad) = check_rays(frame, &rays, &hits);
    assert!(
        bad.is_empty(),
        "{}: {tally}; first disagreements: {:?}",
        accel.name(),
        &bad[..bad.len().min(5)]
            .iter()
            .map(|(i, v)| (rays[*i], *v, hits[*i]))
            .collect::<Vec<_>>()
    );
    tally
}

/// Single-ray hits through `intersect`.
pub fn trace_single<A: Accel>(accel: &A, frame: &Frame, rays: &[Ray]) -> Vec<Option<Hit>> {
    let mut s = A::Scratch::default();
    let _ = s.counters();
    rays.iter()
        .map(|r| accel.intersect(frame, r, &mut s))
        .collect()
}

/// The f64 reference's closest hit of every ray (parallel).
pub fn reference_hits(frame: &Frame, rays: &[Ray]) -> Vec<Option<Hit>> {
    use rayon::prelude::*;
    rays.par_iter()
        .map(|r| dynray::Reference.intersect64(frame, r).map(|h| h.hit))
        .collect()
}

/// Tallies `got` against `want` ray by ray, printing every real disagreement.
pub fn tally(frame: &Frame, rays: &[Ray], got: &[Option<Hit>], want: &[Option<Hit>]) -> Tally {
    let mut t = Tally::default();
    for i in 0..rays.len() {
        let (v, e) = dynray::verify::compare(frame, &rays[i], got[i].as_ref(), want[i].as_ref());
        if v.is_disagreement() {
            eprintln!(
                "ray {i} {:?}: got {:?} want {:?} ({v:?})",
                rays[i], got[i], want[i]
            );
        }
        t.add(v, e);
    }
    t
}

/// Camera rays of a `w × h` image of `scene`'s camera at time `t`, row-major.
pub fn scene_rays(scene: &Scene, t: f32, w: u32, h: u32) -> Vec<Ray> {
    camera_rays(&scene.camera().at(t), w, h)
}

/// f64 slab test of `o + t d`, `t` in `[t0, t1]` (inclusive), against the closed box `b`; a
/// zero direction component hits only from an origin inside that slab.
pub fn slab_f64(o: Vec3A, d: Vec3A, (mut t0, mut t1): (f64, f64), b: &Aabb) -> bool {
    for a in 0..3 {
        let (o, d) = (o[a] as f64, d[a] as f64);
        let (lo, hi) = (b.min[a] as f64, b.max[a] as f64);
        if d == 0.0 {
            if o < lo || o > hi {
                return false;
            }
            continue;
        }
        let (ta, tb) = ((lo - o) / d, (hi - o) / d);
        t0 = t0.max(ta.min(tb));
        t1 = t1.min(ta.max(tb));
    }
    t0 <= t1
}

/// The six permutations of the axes.
pub const PERMS: [[usize; 3]; 6] = [
    [0, 1, 2],
    [0, 2, 1],
    [1, 0, 2],
    [1, 2, 0],
    [2, 0, 1],
    [2, 1, 0],
];

/// `v` with its axes permuted by `p`.
pub fn permute(v: Vec3A, p: [usize; 3]) -> Vec3A {
    Vec3A::new(v[p[0]], v[p[1]], v[p[2]])
}

/// Appends the quad `a b c d` as two triangles.
pub fn quad(p: &mut Vec<Vec3A>, t: &mut Vec<[u32; 3]>, a: Vec3A, b: Vec3A, c: Vec3A, d: Vec3A) {
    let i = p.len() as u32;
    p.extend([a, b, c, d]);
    t.push([i, i + 1, i + 2]);
    t.push([i, i + 2, i + 3]);
}

/// Stacks of axis-aligned square grids in the planes z = 0..layers and x = 0.5..layers (boxes
/// of zero thickness, shared edges and vertices; triangles in the split planes).
pub fn planar_scene(n: u32, layers: u32, offset: Vec3A) -> Frame {
    let (mut p, mut t) = (Vec::new(), Vec::new());
    let s = 1.0 / n as f32 * layers as f32;
    for l in 0..layers {
        let z = l as f32;
        for i in 0..n {
            for j in 0..n {
                let (x0, y0) = (i as f32 * s, j as f32 * s);
                let v = |x: f32, y: f32| offset + Vec3A::new(x, y, z);
                let corners = [v(x0, y0), v(x0 + s, y0), v(x0 + s, y0 + s), v(x0, y0 + s)];
                let [a, b, c, d] = corners;
                quad(&mut p, &mut t, a, b, c, d);
                let u = |y: f32, zz: f32| offset + Vec3A::new(z + 0.5, y, zz);
                let [a, b, c, d] = [u(x0, y0), u(x0 + s, y0), u(x0 + s, y0 + s), u(x0, y0 + s)];
                quad(&mut p, &mut t, a, b, c, d);
            }
        }
    }
    Frame::from_triangles(p, t).unwrap()
}

/// Degenerate (collinear, repeated vertex) and needle triangles, triangles with a NaN or an
/// infinite vertex, and one ordinary triangle above them; with 400 rays from above over all.
pub fn degenerate_case() -> (Frame, Vec<Ray>) {
    let mut p = vec![
        Vec3A::new(0.0, 0.0, 0.0),
        Vec3A::new(1.0, 0.0, 0.0),
        Vec3A::new(2.0, 0.0, 0.0),
        Vec3A::new(0.5, 1e-7, 0.0),
        Vec3A::new(f32::NAN, 0.0, 0.0),
        Vec3A::new(f32::INFINITY, 1.0, 0.0),
        Vec3A::new(0.0, 1.0, 0.0),
    ];
    let mut t = vec![
        [0, 1, 2],
        [0, 0, 1],
        [0, 1, 3],
        [0, 4, 6],
        [0, 5, 6],
        [1, 6, 0],
    ];
    let base = p.len() as u32;
    p.extend([
        Vec3A::new(0.0, 0.0, 1.0),
        Vec3A::new(1.0, 0.0, 1.0),
        Vec3A::new(0.0, 1.0, 1.0),
    ]);
    t.push([base, base + 1, base + 2]);
    let frame = Frame::from_triangles(p, t).unwrap();
    let rays = (0..400)
        .map(|i| {
            let x = (i % 20) as f32 / 19.0 * 1.2 - 0.1;
            let y = (i / 20) as f32 / 19.0 * 1.2 - 0.1;
            Ray::new(
                Vec3A::new(0.4, 0.4, 5.0),
                Vec3A::new(x - 0.4, y - 0.4, -5.0),
            )
        })
        .collect();
    (frame, rays)
}

/// Hits of `rays` as 4-ray packets through `intersect4` (the last packet padded).
pub fn trace_packets4<A: Accel>(acc: &A, frame: &Frame, rays: &[Ray]) -> Vec<Option<Hit>> {
    let mut s = A::Scratch::default();
    rays.chunks(4)
        .flat_map(|c| {
            let mut four = [Ray::new(Vec3A::ZERO, Vec3A::ZERO); 4];
            four[..c.len()].copy_from_slice(c);
            let h = acc.intersect4(frame, &Ray4::from_rays(&four), &mut s);
            h.into_iter().take(c.len()).collect::<Vec<_>>()
        })
        .collect()
}

/// Hits of `rays` through `trace_tile`: one tile when they share an origin, `t_min = 0` and
/// `t_max`; otherwise one tile per ray.
pub fn trace_tiles<A: Accel>(acc: &A, frame: &Frame, rays: &[Ray]) -> Vec<Option<Hit>> {
    let mut s = A::Scratch::default();
    let Some(first) = rays.first() else {
        return Vec::new();
    };
    let common = |r: &Ray| r.origin == first.origin && r.t_min == 0.0 && r.t_max == first.t_max;
    let mut tile = |origin: Vec3A, dirs: &[Vec3A], width: u32, t_max: f32| {
        let tile = TileRays {
            origin,
            dirs,
            width,
            t_max,
        };
        let mut out = vec![None; dirs.len()];
        acc.trace_tile(frame, &tile, &mut out, &mut s);
        out
    };
    if !rays.iter().all(common) {
        return rays
            .iter()
            .map(|r| tile(r.origin, &[r.dir], 1, r.t_max)[0])
            .collect();
    }
    let dirs: Vec<Vec3A> = rays.iter().map(|r| r.dir).collect();
    let w = (rays.len() as f64).sqrt().max(1.0) as u32;
    tile(first.origin, &dirs, w, first.t_max)
}

/// The full shading mode's film of `scene` at time 0, `size × size` pixels with the `aovs`
/// channels, traced by the f64 reference under the default shading (the set-up the material,
/// light and file-normal tests share).
pub fn render_full_reference(scene: &Scene, size: u32, aovs: Aovs) -> dynray::Film {
    let mut frame = scene.frame();
    scene.evaluate(0.0, &mut frame);
    let mut accel = dynray::Reference;
    accel.update(&frame).unwrap();
    let settings = RenderSettings {
        width: size,
        height: size,
        tiles_per_thread: 2,
        aovs,
    };
    let mut film = dynray::Film::default();
    Renderer::new()
        .render_full(
            &accel,
            scene,
            &frame,
            &settings,
            &dynray::Shading::default(),
            &mut film,
        )
        .unwrap();
    film
}
