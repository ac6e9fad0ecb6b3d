//! The speed-against-error report: every structure on the same frames of one scene at one
//! resolution, side by side with the **oracle floor**, each checked ray by ray against the f64
//! [`Reference`](crate::Reference) on a sample of rays.
//!
//! Governing figures, per structure and over all measured frames:
//! `Mrays/s = rays / trace time`, `frame ms = update ms + trace ms`, disagreement rate
//! `= (holes + false hits + leaks + wrong triangle + t error) / checked rays` as judged by [`crate::verify::compare`].
//! The oracle floor is the time to test each ray of the same tiles against only the triangle it
//! truly hits (a ray that misses still pays its ray setup), with the same kernel width as the
//! structures: what tracing would cost with a perfect acceleration structure.
//!
//! Output: [`Report::write_csv`], [`Report::write_markdown`], [`Report::write_svg`] and
//! [`Report::to_json`].

mod output;
mod plot;
mod shadow;

pub use plot::CLASSES;

pub use output::CSV_HEADER;

use crate::accel::{Accel, AccelKind, AccelVisitor, ReferenceIndex, TileRays};
use crate::error::{Error, Result};
use crate::math::{Hit, Ray};
use crate::render::{RenderSettings, Renderer, TileLayout};
use crate::scene::procedural::Rng;
use crate::scene::{Frame, Scene};
use crate::simd::{intersect_tri4, F32x4, RayPre4};
use crate::verify::{compare, Tally};
use glam::Vec3A;
use rayon::prelude::*;
use std::time::Instant;

/// What to measure.
#[derive(Clone, Debug, PartialEq)]
pub struct BenchConfig {
    /// Name of the scene (for the report).
    pub scene_name: String,
    /// Image width of the traced frames.
    pub width: u32,
    /// Image height of the traced frames.
    pub height: u32,
    /// Frame numbers to run, in order (each structure is updated on each, in this order).
    pub frames: Vec<u32>,
    /// Rays per frame checked against the f64 reference (sampled with a fixed seed).
    pub check_rays: usize,
    /// Brute-force structures (the f64 reference and the f32 brute forces) are timed only when
    /// `triangles × rays per frame` is at most this.
    pub brute_max_work: u64,
    /// `k` in `k·n` tiles.
    pub tiles_per_thread: u32,
    /// Seed of the ray sample.
    pub seed: u64,
}

impl BenchConfig {
    /// Defaults: 256², 3 frames, 4096 checked rays per frame.
    pub fn new(scene_name: impl Into<String>) -> Self {
        Self {
            scene_name: scene_name.into(),
            width: 256,
            height: 256,
            frames: vec![0, 1, 2],
            check_rays: 4096,
            brute_max_work: 200_000_000,
            tiles_per_thread: crate::render::DEFAULT_TILES_PER_THREAD,
            seed: 1,
        }
    }

    fn validate(&self) -> Result<()> {
        RenderSettings {
            width: self.width,
            height: self.height,
            tiles_per_thread: self.tiles_per_thread,
            aovs: Default::default(),
        }
        .validate()?;
        if self.frames.is_empty() {
            return Err(Error::arg("frames", "no frame to measure"));
        }
        Ok(())
    }

    fn settings(&self) -> RenderSettings {
        RenderSettings {
            width: self.width,
            height: self.height,
            tiles_per_thread: self.tiles_per_thread,
            aovs: Default::default(),
        }
    }
}

/// One row of the report: a structure (with its knob settings) or the oracle floor.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// The structure's one name ([`Accel::name`], the command line's [`AccelKind::name`]).
    pub structure: String,
    /// What the name leaves out: the structure `auto` picked ([`Accel::picked`]), or the rays
    /// the row measures when they are not camera rays (`shadow rays`).
    pub detail: Option<String>,
    /// Mean update (build or refit) time per frame.
    pub update_ms: f64,
    /// Mean trace time per frame.
    pub trace_ms: f64,
    /// Rays traced per frame.
    pub rays_per_frame: u64,
    /// Ray–triangle tests per ray (`None` without the `stats` feature, or when the structure does
    /// not count them: a counter that stays at zero).
    pub tri_tests_per_ray: Option<f64>,
    /// Traversal steps per ray (`None` without the `stats` feature or when not counted).
    pub steps_per_ray: Option<f64>,
    /// Sampled rays against the reference, over all frames.
    pub tally: Tally,
    /// Bytes held after the last update.
    pub memory_bytes: usize,
    /// One-time preprocessing before frame 0 (the space-time kd-tree's build from the whole
    /// animation); `None` for structures that only update per frame.
    pub preprocess_ms: Option<f64>,
    /// Mean update time split by level (two-level structures only: [`Accel::update_split`]).
    pub update_split: Option<crate::accel::UpdateSplit>,
}

impl Row {
    /// The name with its detail, for tables and plots (`auto (bvh)`).
    pub fn label(&self) -> String {
        match &self.detail {
            Some(d) => format!("{} ({d})", self.structure),
            None => self.structure.clone(),
        }
    }

    /// `update + trace`.
    pub fn frame_ms(&self) -> f64 {
        self.update_ms + self.trace_ms
    }
    /// Million rays per second of trace time.
    pub fn mrays_per_s(&self) -> f64 {
        if self.trace_ms > 0.0 {
            self.rays_per_frame as f64 / (self.trace_ms * 1e3)
        } else {
            0.0
        }
    }
    /// Real disagreements over sampled rays.
    pub fn disagreement_rate(&self) -> f64 {
        if self.tally.rays == 0 {
            0.0
        } else {
            self.tally.disagreements() as f64 / self.tally.rays as f64
        }
    }
    /// True when the structure disagrees with the reference on any sampled ray.
    pub fn flagged(&self) -> bool {
        self.tally.disagreements() > 0
    }
}

/// The oracle floor of the measured frames.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Oracle {
    /// Mean time per frame to test each ray against its true hit triangle only.
    pub trace_ms: f64,
    /// Rays per frame.
    pub rays_per_frame: u64,
    /// Fraction of rays that hit something.
    pub hit_fraction: f64,
}

/// The whole report.
#[derive(Clone, Debug, PartialEq)]
pub struct Report {
    /// The configuration the report was made with.
    pub config: BenchConfig,
    /// Triangles in the scene.
    pub triangles: usize,
    /// Threads of the pool.
    pub threads: usize,
    /// True when built with the `stats` feature (tests and steps per ray are counted).
    pub stats: bool,
    /// One row per structure.
    pub rows: Vec<Row>,
    /// The oracle floor, when measured.
    pub oracle: Option<Oracle>,
    /// Structures not run, with the reason.
    pub skipped: Vec<(String, String)>,
    /// Which row's per-pixel hits defined the oracle's triangles.
    pub oracle_source: String,
    /// True when the scene has single-sided or alpha-masked materials, which every structure
    /// but Embree's honours (`docs/culling.md`).
    pub culls: bool,
}

/// Frames evaluated once and shared by every structure, with the sampled rays and their
/// reference hits.
pub struct Fixture {
    /// The frames to trace.
    pub frames: Vec<Frame>,
    /// Per frame: sampled pixel indices (row-major), their rays and reference hits.
    pub samples: Vec<Sample>,
    cameras: Vec<crate::scene::Camera>,
}

/// The checked rays of one frame.
pub struct Sample {
    /// Sampled pixel indices.
    pub pixels: Vec<usize>,
    /// Their camera rays.
    pub rays: Vec<Ray>,
    /// The reference's hits.
    pub want: Vec<Option<Hit>>,
}

impl Fixture {
    /// Evaluates `config.frames` of `scene` and traces the sampled rays with the reference.
    pub fn new(scene: &Scene, config: &BenchConfig) -> Result<Self> {
        Self::with_progress(scene, config, &|_| {})
    }

    /// [`Fixture::new`], calling `progress(rays)` after each chunk of rays the reference traced
    /// (from the rayon workers: it must be cheap and thread safe).
    pub fn with_progress(
        scene: &Scene,
        config: &BenchConfig,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<Self> {
        config.validate()?;
        let mut frames = Vec::with_capacity(config.frames.len());
        let mut samples = Vec::with_capacity(config.frames.len());
        let mut cameras = Vec::with_capacity(config.frames.len());
        let n_pixels = config.width as usize * config.height as usize;
        for (fi, &f) in config.frames.iter().enumerate() {
            let mut frame = scene.frame();
            scene.evaluate(scene.frame_time(f), &mut frame);
            let camera = scene.camera().at(frame.time());
            let basis = camera.basis(config.width, config.height);
            let mut rng = Rng::new(config.seed ^ (fi as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
            let pixels: Vec<usize> = if config.check_rays >= n_pixels {
                (0..n_pixels).collect()
            } else {
                (0..config.check_rays)
                    .map(|_| (rng.next_u64() % n_pixels as u64) as usize)
                    .collect()
            };
            let rays: Vec<Ray> = pixels
                .iter()
                .map(|&p| {
                    let (x, y) = (
                        (p % config.width as usize) as u32,
                        (p / config.width as usize) as u32,
                    );
                    Ray::new(basis.origin(x, y), basis.dir(x, y))
                })
                .collect();
            let index = ReferenceIndex::new(&frame);
            let want = rays
                .par_chunks(1024)
                .flat_map_iter(|chunk| {
                    let hits: Vec<Option<Hit>> =
                        chunk.iter().map(|r| index.intersect(&frame, r)).collect();
                    progress(chunk.len() as u64);
                    hits
                })
                .collect();
            frames.push(frame);
            samples.push(Sample { pixels, rays, want });
            cameras.push(camera);
        }
        Ok(Self {
            frames,
            samples,
            cameras,
        })
    }
}

/// Per-pixel hit triangles (row-major) of every frame, kept from one exact structure to define
/// the oracle floor.
type PixelTris = Vec<Vec<Option<u32>>>;

/// Runs `accel` over the fixture's frames: returns its row and, when asked, its per-pixel hits.
pub fn run_structure<A: Accel>(
    mut accel: A,
    fixture: &Fixture,
    config: &BenchConfig,
    keep_hits: bool,
) -> Result<(Row, Option<PixelTris>)> {
    let settings = config.settings();
    let mut renderer = Renderer::<A>::new();
    let mut update = 0.0;
    let mut trace = 0.0;
    let mut tally = Tally::default();
    let mut memory = 0;
    let mut kept = keep_hits.then(Vec::new);
    let mut split: Option<crate::accel::UpdateSplit> = None;
    // Warm-up, untimed: the first frame once (thread pools, page faults, a refit's first build),
    // so that the timed frames measure the steady per-frame cost.
    if let (Some(frame), Some(camera)) = (fixture.frames.first(), fixture.cameras.first()) {
        accel.update(frame)?;
        renderer.trace(&accel, frame, camera, &settings)?;
    }
    let _ = renderer.take_counters();
    for ((frame, sample), camera) in fixture
        .frames
        .iter()
        .zip(&fixture.samples)
        .zip(&fixture.cameras)
    {
        let t0 = Instant::now();
        let st = accel.update(frame)?;
        let t1 = Instant::now();
        if let Some(u) = accel.update_split() {
            let a = split.get_or_insert_with(Default::default);
            a.top_ms += u.top_ms;
            a.rigid_ms += u.rigid_ms;
            a.deforming_ms += u.deforming_ms;
            a.moving_triangles = u.moving_triangles;
            a.rigid_triangles = u.rigid_triangles;
        }
        renderer.trace(&accel, frame, camera, &settings)?;
        let t2 = Instant::now();
        update += (t1 - t0).as_secs_f64() * 1e3;
        trace += (t2 - t1).as_secs_f64() * 1e3;
        memory = st.memory_bytes;
        let hits = renderer.hits_row_major();
        for ((&p, r), w) in sample.pixels.iter().zip(&sample.rays).zip(&sample.want) {
            let (v, e) = compare(frame, r, hits[p].as_ref(), w.as_ref());
            tally.add(v, e);
        }
        if let Some(k) = kept.as_mut() {
            k.push(hits.iter().map(|h| h.map(|h| h.tri)).collect());
        }
    }
    let counters = renderer.take_counters();
    let nf = fixture.frames.len().max(1) as f64;
    // A counter that stayed at zero was not counted by this structure (Embree counts nothing
    // inside itself, obvhs's traversal no steps): shown as `-`, not as a perfect 0.
    let per_ray = |x: u64| {
        (cfg!(feature = "stats") && counters.rays > 0 && x > 0)
            .then(|| x as f64 / counters.rays as f64)
    };
    let row = Row {
        structure: accel.name(),
        detail: accel.picked(),
        update_ms: update / nf,
        trace_ms: trace / nf,
        rays_per_frame: config.width as u64 * config.height as u64,
        tri_tests_per_ray: per_ray(counters.tri_tests),
        steps_per_ray: per_ray(counters.steps),
        tally,
        memory_bytes: memory,
        preprocess_ms: None,
        update_split: split.map(|u| crate::accel::UpdateSplit {
            top_ms: u.top_ms / nf,
            rigid_ms: u.rigid_ms / nf,
            deforming_ms: u.deforming_ms / nf,
            ..u
        }),
    };
    Ok((row, kept))
}

/// Times the oracle floor over the fixture's frames with the per-pixel triangles `tris`
/// (perspective cameras: its packets share the eye as origin; [`Report`] leaves it out for
/// orthographic ones).
pub fn run_oracle(fixture: &Fixture, config: &BenchConfig, tris: &PixelTris) -> Oracle {
    let threads = rayon::current_num_threads().max(1) as u32;
    let layout = TileLayout::new(
        config.width,
        config.height,
        threads * config.tiles_per_thread,
    );
    let mut total = 0.0;
    let mut hits = 0u64;
    for ((frame, camera), tri) in fixture.frames.iter().zip(&fixture.cameras).zip(tris) {
        let basis = camera.basis(config.width, config.height);
        let t0 = Instant::now();
        let found: u64 = (0..layout.tiles())
            .into_par_iter()
            .with_max_len(1)
            .map_init(Vec::new, |dirs, ti| {
                let (x0, y0, w, h) = layout.tile_rect(ti);
                dirs.clear();
                for y in y0..y0 + h {
                    for x in x0..x0 + w {
                        dirs.push(basis.dir(x, y));
                    }
                }
                let tile = TileRays {
                    origin: basis.eye,
                    dirs,
                    width: w,
                    t_max: f32::INFINITY,
                };
                // Packets of four consecutive rays of a tile row, as the 4-wide structures trace
                // them, set up lane-parallel as the grid's packets are (`RayPre4::from_dirs`):
                // each packet is tested once per distinct triangle its rays truly hit
                // (`simd::intersect_tri4`); a packet of misses pays only its ray setup.
                let mut n = 0u64;
                for y in 0..h {
                    for x in (0..w).step_by(4) {
                        let lanes = (w - x).min(4) as usize;
                        let base = (y * w + x) as usize;
                        let four: [Vec3A; 4] =
                            std::array::from_fn(|l| tile.dirs[base + l.min(lanes - 1)]);
                        let pre = RayPre4::from_dirs(tile.origin, &four, lanes);
                        let row = ((y0 + y) * config.width + x0 + x) as usize;
                        let mut targets: [Option<u32>; 4] = [None; 4];
                        for (l, t) in targets.iter_mut().enumerate().take(lanes) {
                            *t = tri[row + l];
                        }
                        let mut hit = 0u32;
                        for l in 0..lanes {
                            let Some(t) = targets[l] else { continue };
                            if targets[..l].contains(&Some(t)) {
                                continue;
                            }
                            let [a, b, c] = frame.tri(t);
                            let (m, _, _, _) =
                                intersect_tri4(&pre, a, b, c, F32x4::splat(f32::INFINITY));
                            hit |= m.bitmask();
                        }
                        n += std::hint::black_box(hit).count_ones() as u64;
                    }
                }
                n
            })
            .sum();
        total += t0.elapsed().as_secs_f64() * 1e3;
        hits += found;
    }
    let nf = fixture.frames.len().max(1) as f64;
    let rays = config.width as u64 * config.height as u64;
    Oracle {
        trace_ms: total / nf,
        rays_per_frame: rays,
        hit_fraction: hits as f64 / (rays as f64 * nf),
    }
}

/// True for the structures that test every triangle for every ray.
pub fn is_brute_force(kind: AccelKind) -> bool {
    matches!(
        kind,
        AccelKind::Reference | AccelKind::Brute | AccelKind::BruteMt
    )
}

struct RunKind<'a> {
    fixture: &'a Fixture,
    config: &'a BenchConfig,
    keep: bool,
    /// When `visit` was called: the time to the visit is the preprocessing.
    start: Instant,
}

impl AccelVisitor for RunKind<'_> {
    type Output = Result<(Row, Option<PixelTris>)>;
    fn visit<A: Accel + 'static>(self, accel: A) -> Self::Output {
        let prep = self.start.elapsed().as_secs_f64() * 1e3;
        let (mut row, hits) = run_structure(accel, self.fixture, self.config, self.keep)?;
        row.preprocess_ms = Some(prep);
        Ok((row, hits))
    }
}

impl Report {
    /// Runs `kinds` on `scene` as `config` says, on the current rayon pool.
    pub fn run(scene: &Scene, kinds: &[AccelKind], config: &BenchConfig) -> Result<Report> {
        let fixture = Fixture::new(scene, config)?;
        Self::run_on(scene, &fixture, kinds, config, &mut |_| {})
    }

    /// Runs `kinds` on a fixture made from `scene` and `config`, calling `started(kind)` before
    /// each structure.
    pub fn run_on(
        scene: &Scene,
        fixture: &Fixture,
        kinds: &[AccelKind],
        config: &BenchConfig,
        started: &mut dyn FnMut(AccelKind),
    ) -> Result<Report> {
        let mut report = Report::empty(scene.triangle_count(), config.clone());
        report.culls = fixture
            .frames
            .first()
            .is_some_and(|f| f.hit_filter().is_some());
        let work = scene.triangle_count() as u64 * config.width as u64 * config.height as u64;
        for &kind in kinds {
            if is_brute_force(kind) && work > config.brute_max_work {
                report.skipped.push((
                    kind.name().to_string(),
                    format!(
                        "brute force: {} triangles x {} rays = {:.1e} tests per frame exceeds --brute-max-work {:.1e} (the f64 reference still checks the {} sampled rays per frame)",
                        scene.triangle_count(),
                        config.width as u64 * config.height as u64,
                        work as f64,
                        config.brute_max_work as f64,
                        config
                            .check_rays
                            .min(config.width as usize * config.height as usize)
                    ),
                ));
                continue;
            }
            started(kind);
            if shadow::on_shadow_rays(kind) {
                report
                    .rows
                    .push(shadow::run_shadow_row(kind, fixture, config)?);
                continue;
            }
            let keep = report.oracle.is_none();
            // `visit`: the space-time kd-tree preprocesses the whole animation first.
            let start = Instant::now();
            let (mut row, hits) = kind.visit(
                scene,
                RunKind {
                    fixture,
                    config,
                    keep,
                    start,
                },
            )??;
            row.preprocess_ms = row.preprocess_ms.filter(|_| kind.preprocesses());
            // The oracle's triangles come from the first structure that agrees on every sampled
            // ray (its per-pixel hits are then exact up to edge ambiguity). The floor's packets
            // share the eye as origin, so an orthographic camera (an origin per pixel) has none.
            let perspective = fixture.cameras.iter().all(|c| c.ortho.is_none());
            if let (Some(h), false, true) = (hits, row.flagged(), perspective) {
                report.oracle = Some(run_oracle(fixture, config, &h));
                report.oracle_source = row.structure.clone();
            }
            report.rows.push(row);
        }
        Ok(report)
    }

    /// A report with no rows yet (add rows with [`Report::push`]).
    pub fn empty(triangles: usize, config: BenchConfig) -> Report {
        Report {
            config,
            triangles,
            threads: rayon::current_num_threads(),
            stats: cfg!(feature = "stats"),
            rows: Vec::new(),
            oracle: None,
            skipped: Vec::new(),
            oracle_source: String::new(),
            culls: false,
        }
    }

    /// Adds a row (e.g. a structure run with [`run_structure`] that is not an `AccelKind`).
    pub fn push(&mut self, row: Row) {
        self.rows.push(row);
    }

    /// The fastest row of the coherent 16-ray Embree packets (default flags, not ROBUST: flat
    /// rebuilt, flat refitted, or instanced), the bar on primary rays, if one was run.
    pub fn embree16(&self) -> Option<&Row> {
        self.rows
            .iter()
            .filter(|r| {
                r.structure.starts_with("embree")
                    && r.structure.ends_with("-16")
                    && !r.structure.contains("robust")
            })
            .min_by(|a, b| a.frame_ms().total_cmp(&b.frame_ms()))
    }
}
