//! Helpers shared by the integration tests.
#![allow(dead_code)]

use dynray::verify::{check_rays, Tally};
use dynray::{Accel, Scratch};
use dynray::{Aovs, RenderSettings, Renderer};
use dynray::{Camera, Frame};
use dynray::{Hit, Ray};

/// Camera rays of a `w × h` image, row-major.
pub fn camera_rays(camera: &Camera, w: u32, h: u32) -> Vec<Ray> {
    let b = camera.basis(w, h);
    (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .map(|(x, y)| Ray::new(b.eye, b.dir(x, y)))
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
