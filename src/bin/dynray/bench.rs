//! `dynray bench`: every structure on the same frames, side by side with the oracle floor and the
//! f64 reference; writes `report.csv`, `report.md`, `speed-vs-error.svg` (and `report.json`).

use crate::args::{parse_frames, parse_size};
use crate::scene_arg::{self, SceneArgs};
use anyhow::{bail, Context, Result};
use dynray::accel::AccelKind;
use dynray::render::DEFAULT_TILES_PER_THREAD;
use dynray::report::{BenchConfig, Report};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Frames to measure: `A..B` (B excluded), `A..=B`, or one frame `A`.
    #[arg(long, default_value = "0..3")]
    pub frames: String,
    /// Image size WIDTHxHEIGHT.
    #[arg(long, default_value = "512x512")]
    pub size: String,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Comma-separated structures (default: every structure this build has).
    #[arg(long)]
    pub structures: Option<String>,
    /// Rays per frame checked against the f64 reference (a fixed-seed sample of the pixels), or
    /// `all` for every ray of every frame.
    #[arg(long, default_value = "4096")]
    pub check_rays: String,
    /// Time brute-force structures only while triangles x rays per frame stays under this.
    #[arg(long, default_value_t = 200_000_000)]
    pub brute_max_work: u64,
    /// k in k·n tiles (n = threads).
    #[arg(long, default_value_t = DEFAULT_TILES_PER_THREAD)]
    pub tiles_per_thread: u32,
    /// Output folder.
    #[arg(long, default_value = "bench-out")]
    pub out: PathBuf,
    /// Also write report.json (and print it instead of the table).
    #[arg(long)]
    pub json: bool,
}

/// `all` (every pixel: `usize::MAX`) or a whole number.
pub fn parse_check_rays(s: &str) -> Result<usize> {
    if s.trim() == "all" {
        return Ok(usize::MAX);
    }
    s.trim()
        .parse()
        .with_context(|| format!("--check-rays `{s}`: expected a whole number or `all`"))
}

pub fn run(a: BenchArgs) -> Result<()> {
    let (width, height) = parse_size(&a.size)?;
    let frames = parse_frames(&a.frames)?;
    let check_rays = parse_check_rays(&a.check_rays)?;
    if a.threads == Some(0) {
        bail!("--threads 0: need at least one thread");
    }
    let kinds: Vec<AccelKind> = match a.structures.as_deref() {
        None => AccelKind::ALL.to_vec(),
        Some(s) => s
            .split(',')
            .map(|n| AccelKind::parse(n.trim()))
            .collect::<Result<_, _>>()?,
    };
    if kinds.is_empty() {
        bail!("--structures: no structure named");
    }
    let scene = scene_arg::load(&a.scene)?;
    let last = scene.frame_count().max(1);
    let frames: Vec<u32> = frames.filter(|&f| f < last).collect();
    if frames.is_empty() {
        bail!("--frames {}: the scene has frames 0..{last} only", a.frames);
    }
    let name = a.scene.scene.clone().unwrap_or_else(|| "default".into());
    let config = BenchConfig {
        scene_name: name,
        width,
        height,
        frames,
        check_rays,
        brute_max_work: a.brute_max_work,
        tiles_per_thread: a.tiles_per_thread,
        seed: 1,
    };
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(n) = a.threads {
        pool = pool.num_threads(n);
    }
    let pool = pool.build().context("starting the thread pool")?;
    let report = pool.install(|| Report::run(&scene, &kinds, &config))?;
    report
        .write_all(&a.out, a.json)
        .with_context(|| format!("writing the report into {}", a.out.display()))?;
    if a.json {
        println!("{}", report.to_json());
    } else {
        print!("{}", report.to_markdown());
        println!(
            "\nwrote {}/report.csv, report.md, speed-vs-error.svg",
            a.out.display()
        );
    }
    Ok(())
}
