//! Fuzzes every structure against the f64 reference: the input bytes become a triangle soup
//! (coordinates on a coarse lattice, so shared edges and vertices, axis-parallel and coincident
//! triangles and degenerate ones are common) and rays (lattice origins and directions, with zero
//! components); every exact structure of `AccelKind::ALL` that builds from one frame must agree
//! with the reference on every ray (`dynray::verify::compare`: ties and edge-ambiguous grazes and
//! range ends allowed) and `occluded` must agree with `intersect`. The inexact knobs
//! (`AccelKind::is_exact` false: Möller–Trumbore, no fallback, Embree) are measured by the report,
//! not held to agreement.
#![no_main]

use dynray::{Accel, AccelKind, AccelVisitor, Reference};
use dynray::Ray;
use dynray::{Frame, Scene};
use glam::Vec3A;
use libfuzzer_sys::fuzz_target;

/// A lattice coordinate from one byte: −8..=7 in steps of 0.5, with a few large offsets.
fn coord(b: u8) -> f32 {
    let v = (b & 0x1f) as f32 * 0.5 - 8.0;
    match b >> 5 {
        7 => v * 1e3,
        6 => v + 1e-3,
        _ => v,
    }
}

fn vec(b: &[u8]) -> Vec3A {
    Vec3A::new(coord(b[0]), coord(b[1]), coord(b[2]))
}

struct Check<'a> {
    frame: &'a Frame,
    rays: &'a [Ray],
}

impl AccelVisitor for Check<'_> {
    type Output = ();
    fn visit<A: Accel + 'static>(self, mut accel: A) {
        if accel.update(self.frame).is_err() {
            return;
        }
        let mut s = A::Scratch::default();
        let mut rs = <Reference as Accel>::Scratch::default();
        for ray in self.rays {
            let want = Reference.intersect(self.frame, ray, &mut rs);
            let got = accel.intersect(self.frame, ray, &mut s);
            let (v, _) = dynray::verify::compare(self.frame, ray, got.as_ref(), want.as_ref());
            assert!(
                !v.is_disagreement(),
                "{}: {v:?} on {ray:?}: got {got:?}, want {want:?}",
                accel.name()
            );
            assert_eq!(
                accel.occluded(self.frame, ray, &mut s),
                got.is_some(),
                "{}: occluded disagrees with intersect on {ray:?}",
                accel.name()
            );
        }
    }
}

fuzz_target!(|data: &[u8]| {
    let Some((&n, rest)) = data.split_first() else {
        return;
    };
    let tris = (n % 24) as usize + 1;
    if rest.len() < tris * 9 + 6 {
        return;
    }
    let (geo, rays) = rest.split_at(tris * 9);
    let positions: Vec<Vec3A> = geo.chunks_exact(3).map(vec).collect();
    let triangles: Vec<[u32; 3]> = (0..tris as u32).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
    // Out-of-range indices and non-finite positions are refused here, once, for every structure.
    let Ok(scene) = Scene::from_triangles(positions, triangles) else {
        return;
    };
    let frame = scene.frame();
    let rays: Vec<Ray> = rays
        .chunks_exact(6)
        .take(64)
        .filter_map(|c| {
            let d = vec(&c[3..]);
            (d != Vec3A::ZERO).then(|| Ray::new(vec(c), d))
        })
        .collect();
    for &kind in AccelKind::ALL {
        if kind.is_exact() && !kind.preprocesses() {
            let _ = kind.visit(
                &scene,
                Check {
                    frame: &frame,
                    rays: &rays,
                },
            );
        }
    }
});
