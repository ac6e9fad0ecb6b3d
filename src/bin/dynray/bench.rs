//! `dynray bench`: every structure on the same frames, side by side with the oracle floor and the
//! f64 reference; writes `report.csv`, `report.md`, `speed-vs-error.svg` (and `report.json`).

use crate::args::{parse_frames, parse_size};
use crate::scene_arg::{self, SceneArgs};
use anyhow::{bail, Context, Result};
use dynray::report::{BenchConfig, Report};
use dynray::AccelKind;
use dynray::Scene;
use dynray::DEFAULT_TILES_PER_THREAD;
use std::path::PathBuf;

#[derive(clap::Args, Debug, Clone)]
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
    /// Run the scenes of a list file instead of one SCENE (the real-scene suite:
    /// `benches/real-scenes.txt`) and write `summary.{md,csv,json}` into `--out`.
    #[arg(long, conflicts_with = "scene")]
    pub suite: Option<PathBuf>,
    /// With `--suite`: the image sizes to run every scene at.
    #[arg(long, default_value = "256x256,1024x1024")]
    pub sizes: String,
    /// With `--suite`: run only these scenes of the list (comma-separated names).
    #[arg(long)]
    pub only: Option<String>,
    /// With `--suite`: also time the first structure on 1 thread (the thread-scaling column).
    #[arg(long)]
    pub scaling: bool,
    /// `full`: also measure every structure in the full shading mode (shadow rays, shading):
    /// the lecture notes' X (ray casting) and Y (+ shade + shadows) frame rates, written to
    /// `xy.md`. `eye` (default): ray casting only.
    #[arg(long, default_value = "eye")]
    pub shade: String,
}

impl BenchArgs {
    /// True when `--shade full` was asked for (validated by [`prepare`]).
    pub fn full(&self) -> bool {
        self.shade == "full"
    }
}

/// A scene, its structures and the measurement plan, validated.
pub struct Prepared {
    pub scene: Scene,
    pub kinds: Vec<AccelKind>,
    pub config: BenchConfig,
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
    if let Some(list) = &a.suite {
        return crate::suite::run(crate::suite::SuiteRun {
            list,
            sizes: &a.sizes,
            threads: a.threads,
            structures: a.structures.as_deref(),
            only: a.only.as_deref(),
            scaling: a.scaling,
            full: a.full(),
            out: &a.out,
        });
    }
    let p = prepare(&a)?;
    let report = measure(&p, a.threads)?;
    report
        .write_all(&a.out, a.json)
        .with_context(|| format!("writing the report into {}", a.out.display()))?;
    if a.full() {
        let rows = crate::xy::measure(&p, a.threads)?;
        let md = crate::xy::markdown(&rows);
        let path = a.out.join("xy.md");
        std::fs::write(&path, &md).with_context(|| format!("writing {}", path.display()))?;
        print!("\n{md}");
    }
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

/// Parses and validates the arguments, loads and frames the scene.
pub fn prepare(a: &BenchArgs) -> Result<Prepared> {
    let (width, height) = parse_size(&a.size)?;
    dynray::ShadeMode::parse(&a.shade)
        .map_err(|_| anyhow::anyhow!("--shade `{}`: not one of eye, full", a.shade))?;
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
    let loaded = scene_arg::load_scene(&a.scene)?;
    let last = loaded.scene.frame_count().max(1);
    let frames: Vec<u32> = frames.filter(|&f| f < last).collect();
    let (Some(&first), Some(&end)) = (frames.first(), frames.last()) else {
        bail!("--frames {}: the scene has frames 0..{last} only", a.frames);
    };
    let (scene, _) = loaded.frame(a.scene.fit, first..end + 1, width, height);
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
    Ok(Prepared {
        scene,
        kinds,
        config,
    })
}

/// Runs every structure of `p` on a pool of `threads` (default: all cores).
pub fn measure(p: &Prepared, threads: Option<usize>) -> Result<Report> {
    measure_kinds(p, &p.kinds, threads)
}

/// Runs `kinds` on `p`'s scene and frames on a pool of `threads`.
pub fn measure_kinds(p: &Prepared, kinds: &[AccelKind], threads: Option<usize>) -> Result<Report> {
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        pool = pool.num_threads(n);
    }
    let pool = pool.build().context("starting the thread pool")?;
    Ok(pool.install(|| Report::run(&p.scene, kinds, &p.config))?)
}
