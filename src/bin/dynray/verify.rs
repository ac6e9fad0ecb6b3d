//! `dynray verify`: every ray of every frame of a scene through the f64 reference and through
//! each structure, with a progress bar; exits non-zero when a structure that must be exact
//! (`AccelKind::is_exact`) disagrees on any ray. Writes the same report as `dynray bench`.

use crate::args::{parse_frames, parse_size};
use crate::scene_arg::{self, SceneArgs};
use anyhow::{bail, Context, Result};
use dynray::report::{is_brute_force, BenchConfig, Fixture, Report};
use dynray::AccelKind;
use dynray::DEFAULT_TILES_PER_THREAD;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct VerifyArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Frames to check: `A..B` (B excluded), `A..=B`, or one frame `A`. Default: every frame.
    #[arg(long)]
    pub frames: Option<String>,
    /// Image size WIDTHxHEIGHT.
    #[arg(long, default_value = "256x256")]
    pub size: String,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Comma-separated structures (default: every exact structure of this build).
    #[arg(long)]
    pub structures: Option<String>,
    /// Refuse scenes where the reference would test more than this many ray–triangle pairs in
    /// all (the f64 brute force traces every ray).
    #[arg(long, default_value_t = 2e11)]
    pub max_work: f64,
    /// Output folder of the report.
    #[arg(long, default_value = "verify-out")]
    pub out: PathBuf,
}

pub fn run(a: VerifyArgs) -> Result<()> {
    let (width, height) = parse_size(&a.size)?;
    if a.threads == Some(0) {
        bail!("--threads 0: need at least one thread");
    }
    let kinds: Vec<AccelKind> = match a.structures.as_deref() {
        None => AccelKind::ALL
            .iter()
            .copied()
            .filter(|k| k.is_exact() && !is_brute_force(*k))
            .collect(),
        Some(s) => s
            .split(',')
            .map(|n| AccelKind::parse(n.trim()))
            .collect::<Result<_, _>>()?,
    };
    if kinds.is_empty() {
        bail!("--structures: no structure named");
    }
    let range = a.frames.as_deref().map(parse_frames).transpose()?;
    let scene = scene_arg::load(&a.scene)?;
    let last = scene.frame_count().max(1);
    let frames: Vec<u32> = range.unwrap_or(0..last).filter(|&f| f < last).collect();
    if frames.is_empty() {
        bail!("--frames: the scene has frames 0..{last} only");
    }
    let rays = frames.len() as u64 * width as u64 * height as u64;
    let work = rays as f64 * scene.triangle_count() as f64;
    if work > a.max_work {
        bail!(
            "{} triangles x {rays} rays = {work:.1e} reference tests exceeds --max-work {:.1e}: check fewer frames or a smaller --size, or sample with `dynray bench --check-rays N`",
            scene.triangle_count(),
            a.max_work
        );
    }
    let config = BenchConfig {
        scene_name: a.scene.scene.clone().unwrap_or_else(|| "default".into()),
        width,
        height,
        frames,
        check_rays: usize::MAX,
        brute_max_work: a.max_work as u64,
        tiles_per_thread: DEFAULT_TILES_PER_THREAD,
        seed: 1,
    };
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(n) = a.threads {
        pool = pool.num_threads(n);
    }
    let pool = pool.build().context("starting the thread pool")?;
    let bar = ProgressBar::new(rays);
    bar.set_style(
        ProgressStyle::with_template("{msg:>24} [{bar:40}] {human_pos}/{human_len} rays ({eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_message("f64 reference");
    let fixture = pool.install(|| Fixture::with_progress(&scene, &config, &|n| bar.inc(n)))?;
    bar.finish_and_clear();
    let sbar = ProgressBar::new(kinds.len() as u64);
    sbar.set_style(
        ProgressStyle::with_template("{msg:>24} [{bar:40}] {pos}/{len} structures")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let report = pool.install(|| {
        Report::run_on(&scene, &fixture, &kinds, &config, &mut |k| {
            sbar.set_message(k.name());
            sbar.inc(1);
        })
    })?;
    sbar.finish_and_clear();
    report
        .write_all(&a.out, true)
        .with_context(|| format!("writing the report into {}", a.out.display()))?;
    println!(
        "{}: {} frame(s) x {}x{} = {rays} rays, every one through the f64 reference",
        config.scene_name,
        config.frames.len(),
        width,
        height
    );
    let mut failed = Vec::new();
    for row in &report.rows {
        let exact = AccelKind::parse(&row.structure).map_or(true, |k| k.is_exact());
        let mark = if row.flagged() && exact {
            failed.push(row.structure.clone());
            "FAIL"
        } else if row.flagged() {
            "inexact"
        } else {
            "ok"
        };
        println!("{mark:>8}  {:<24} {}", row.structure, row.tally);
    }
    for (k, why) in &report.skipped {
        println!(" skipped  {k:<24} {why}");
    }
    if report.culls
        && report
            .rows
            .iter()
            .any(|r| r.structure.starts_with("embree"))
    {
        println!(
            "note: the scene has single-sided or alpha-masked materials; the embree rows trace \
             them double-sided and opaque, so their disagreements include those hits"
        );
    }
    println!(
        "wrote {}/report.md, report.csv, report.json, speed-vs-error.svg",
        a.out.display()
    );
    if !failed.is_empty() {
        bail!(
            "exact structure(s) disagree with the reference: {}",
            failed.join(", ")
        );
    }
    Ok(())
}
