//! Report rows measured on shadow rays: the knobs whose error only shows there.
//!
//! * `kdtree-frustum-corners` bounds each 4×4 block's frustum by its corner rays. Camera tiles
//!   are regular grids (directions affine in the pixel coordinates), where the corners bound every
//!   ray, so it is exact there; shadow tiles towards a point light hold the directions `pᵢ − L` of
//!   scattered hit points, packed as the renderer packs them (per 16×16 screen tile, the pixels
//!   that hit and face the light, row-major, 16 per row), and rays outside the corners' frustum
//!   lose what the culling cut.
//! * `bvh-shadow-eps` replaces the exact shadow rule (`render`'s module docs: from the light to
//!   the point, closest hit decides) by the common ε offset: a ray from the point towards the
//!   light over `t ∈ [SHADOW_EPS, 1]`, shadowed by any hit. Against the exact rule's visibility:
//!   a shadow the exact rule does not cast (acne, or a neighbour within ε) is a **false hit**, a
//!   point lit although the exact rule shadows it (an occluder within ε: a light leak at a
//!   contact) is a **hole**.
//!
//! The light is the renderer's key light ([`Light::key_light`]). Every hit pixel of the frame
//! casts its shadow ray (the camera hits come from our exact BVH), all are traced and timed; the
//! shadow rays of the fixture's checked pixels are compared with the f64 reference
//! ([`verify::compare`], or the exact rule's visibility by the reference).

use super::{BenchConfig, Fixture, Row};
use crate::accel::kdtree::{KdMode, KdTreeAccel};
use crate::accel::{Accel, AccelKind, BvhAccel, BvhMode, ReferenceIndex, TileRays};
use crate::error::Result;
use crate::geom::geometric_normal;
use crate::math::{Hit, Ray};
use crate::render::{lit_by, Light, Renderer, SHADOW_SLACK};
use crate::scene::{CameraBasis, Frame};
use crate::verify::{compare, Tally, Verdict};
use glam::Vec3A;
use std::time::Instant;

/// The parametric offset of `bvh-shadow-eps`: the ray from the point towards the light starts at
/// `t = SHADOW_EPS` of the way.
pub(super) const SHADOW_EPS: f32 = 1e-3;

/// Screen tile and shadow tile width (the renderer's packing).
const TILE: usize = 16;

/// True for the kinds this module measures (on shadow rays, not camera rays).
pub(super) fn on_shadow_rays(kind: AccelKind) -> bool {
    matches!(
        kind,
        AccelKind::KdTreeFrustumCorners | AccelKind::BvhShadowEps
    )
}

/// The shadow rays of one frame: per screen tile, the light-facing hit points.
struct ShadowSet {
    light: Vec3A,
    /// Per shadow tile: directions `p − L`, the pixel of each and its hit.
    tiles: Vec<(Vec<Vec3A>, Vec<usize>, Vec<Hit>)>,
}

impl ShadowSet {
    fn new(
        frame: &Frame,
        hits: &[Option<Hit>],
        basis: &CameraBasis,
        light: Vec3A,
        width: usize,
    ) -> Self {
        let height = hits.len() / width.max(1);
        let mut tiles = Vec::new();
        for ty in (0..height).step_by(TILE) {
            for tx in (0..width).step_by(TILE) {
                let (mut dirs, mut pix, mut hs) = (Vec::new(), Vec::new(), Vec::new());
                for y in ty..(ty + TILE).min(height) {
                    for x in tx..(tx + TILE).min(width) {
                        let i = y * width + x;
                        let Some(h) = hits[i] else { continue };
                        let (px, py) = (x as u32, y as u32);
                        let d = basis.dir(px, py);
                        let p = basis.origin(px, py) + d * h.t;
                        let [a, b, c] = frame.tri(h.tri);
                        let mut n = geometric_normal(a, b, c);
                        if n.dot(d) > 0.0 {
                            n = -n;
                        }
                        if n.dot(light - p) > 0.0 {
                            dirs.push(p - light);
                            pix.push(i);
                            hs.push(h);
                        }
                    }
                }
                if !dirs.is_empty() {
                    tiles.push((dirs, pix, hs));
                }
            }
        }
        Self { light, tiles }
    }

    fn rays(&self) -> usize {
        self.tiles.iter().map(|t| t.0.len()).sum()
    }
}

/// Runs `kind` (one of [`on_shadow_rays`]) over the fixture's frames on shadow rays.
pub(super) fn run_shadow_row(
    kind: AccelKind,
    fixture: &Fixture,
    config: &BenchConfig,
) -> Result<Row> {
    let settings = config.settings();
    let mut camera_bvh = BvhAccel::new(BvhMode::Refit);
    let mut renderer = Renderer::<BvhAccel>::new();
    let mut knob = KdTreeAccel::new(KdMode::FrustumCorners);
    let mut eps_bvh = BvhAccel::new(BvhMode::Refit);
    let (mut update, mut trace, mut rays, mut memory) = (0.0, 0.0, 0u64, 0usize);
    let mut tally = Tally::default();
    for ((frame, sample), camera) in fixture
        .frames
        .iter()
        .zip(&fixture.samples)
        .zip(&fixture.cameras)
    {
        camera_bvh.update(frame)?;
        renderer.trace(&camera_bvh, frame, camera, &settings)?;
        let basis = camera.basis(config.width, config.height);
        let light = match Light::key_light(camera) {
            Light::Point { position, .. } => position,
            Light::Directional { .. } | Light::Punctual { .. } => continue,
        };
        let set = ShadowSet::new(
            frame,
            &renderer.hits_row_major(),
            &basis,
            light,
            config.width as usize,
        );
        rays += set.rays() as u64;
        let checked: std::collections::HashSet<usize> = sample.pixels.iter().copied().collect();
        let t0 = Instant::now();
        let st = if kind == AccelKind::BvhShadowEps {
            eps_bvh.update(frame)?
        } else {
            knob.update(frame)?
        };
        memory = st.memory_bytes;
        let t1 = Instant::now();
        if kind == AccelKind::BvhShadowEps {
            let lit = eps_visibility(&eps_bvh, frame, &set);
            trace += t1.elapsed().as_secs_f64() * 1e3;
            check_eps(frame, &set, &lit, &checked, &mut tally);
        } else {
            let got = trace_tiles(&knob, frame, &set);
            trace += t1.elapsed().as_secs_f64() * 1e3;
            check_hits(frame, &set, &got, &checked, &mut tally);
        }
        update += (t1 - t0).as_secs_f64() * 1e3;
    }
    let nf = fixture.frames.len().max(1) as f64;
    Ok(Row {
        structure: kind.name().to_string(),
        detail: Some("shadow rays".into()),
        update_ms: update / nf,
        trace_ms: trace / nf,
        rays_per_frame: (rays as f64 / nf) as u64,
        tri_tests_per_ray: None,
        steps_per_ray: None,
        tally,
        memory_bytes: memory,
        preprocess_ms: None,
        update_split: None,
    })
}

/// The knob's closest hits of every shadow tile.
fn trace_tiles<A: Accel>(accel: &A, frame: &Frame, set: &ShadowSet) -> Vec<Vec<Option<Hit>>> {
    let mut s = A::Scratch::default();
    set.tiles
        .iter()
        .map(|(dirs, _, _)| {
            let mut out = vec![None; dirs.len()];
            let tile = TileRays {
                origin: set.light,
                dirs,
                width: dirs.len().min(TILE) as u32,
                t_max: 1.0 + SHADOW_SLACK,
            };
            accel.trace_tile(frame, &tile, &mut out, &mut s);
            out
        })
        .collect()
}

/// The ε rule's visibility of every shadow point.
fn eps_visibility<A: Accel>(accel: &A, frame: &Frame, set: &ShadowSet) -> Vec<Vec<bool>> {
    let mut s = A::Scratch::default();
    set.tiles
        .iter()
        .map(|(dirs, _, _)| {
            dirs.iter()
                .map(|&d| {
                    let p = set.light + d;
                    let ray = Ray::new(p, set.light - p).with_range(SHADOW_EPS, 1.0);
                    !accel.occluded(frame, &ray, &mut s)
                })
                .collect()
        })
        .collect()
}

/// Compares the knob's shadow hits of the checked pixels with the reference's.
fn check_hits(
    frame: &Frame,
    set: &ShadowSet,
    got: &[Vec<Option<Hit>>],
    checked: &std::collections::HashSet<usize>,
    tally: &mut Tally,
) {
    let reference = ReferenceIndex::new(frame);
    for ((dirs, pix, _), g) in set.tiles.iter().zip(got) {
        for ((&d, &i), h) in dirs.iter().zip(pix).zip(g) {
            if checked.contains(&i) {
                let ray = Ray::new(set.light, d).with_range(0.0, 1.0 + SHADOW_SLACK);
                let want = reference.intersect(frame, &ray);
                let (v, e) = compare(frame, &ray, h.as_ref(), want.as_ref());
                tally.add(v, e);
            }
        }
    }
}

/// Compares the ε rule's visibility of the checked pixels with the exact rule's (reference).
fn check_eps(
    frame: &Frame,
    set: &ShadowSet,
    lit: &[Vec<bool>],
    checked: &std::collections::HashSet<usize>,
    tally: &mut Tally,
) {
    let reference = ReferenceIndex::new(frame);
    for ((dirs, pix, hs), l) in set.tiles.iter().zip(lit) {
        for (((&d, &i), h), &lit_eps) in dirs.iter().zip(pix).zip(hs).zip(l) {
            if checked.contains(&i) {
                let ray = Ray::new(set.light, d).with_range(0.0, 1.0 + SHADOW_SLACK);
                let want = reference.intersect(frame, &ray);
                let v = match (lit_by(want, h.tri), lit_eps) {
                    (true, false) => Verdict::FalseHit,
                    (false, true) => Verdict::Hole,
                    _ => Verdict::Agree,
                };
                tally.add(v, 0.0);
            }
        }
    }
}
