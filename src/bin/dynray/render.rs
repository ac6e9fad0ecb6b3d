//! `dynray render`: frames to EXR (plus optional PNG previews), resumable and shardable.

use crate::args::{frame_path, parse_frames, parse_shard, parse_size};
use crate::scene_arg::{self, SceneArgs};
use anyhow::{bail, Context, Result};
use dynray::accel::{Accel, AccelKind, AccelVisitor};
use dynray::io::exr::{write_exr_with, write_png, ExrCompression};
use dynray::render::{Aovs, Film, RenderSettings, Renderer, DEFAULT_TILES_PER_THREAD};
use dynray::scene::Scene;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(clap::Args, Debug)]
pub struct RenderArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Frames to render: `A..B` (B excluded), `A..=B`, or one frame `A`. Default: the whole
    /// animation.
    #[arg(long)]
    pub frames: Option<String>,
    /// Image size WIDTHxHEIGHT.
    #[arg(long, default_value = "512x512")]
    pub size: String,
    /// Output pattern; the last run of `#` becomes the zero-padded frame number.
    #[arg(long, default_value = "out/frame_####.exr")]
    pub out: String,
    /// Channels: comma-separated color, z, normal, tri, mesh (or all).
    #[arg(long, default_value = "color,z")]
    pub aov: String,
    /// Acceleration structure (`dynray bench --help` and README list them): grid-cgt (per-frame
    /// grid, coherent grid traversal), grid, kdtree, kdtree-packet, kdtree-frustum, spacetime,
    /// obvhs-rebuild, obvhs-refit, obvhs-cwbvh, bvh (our 4-wide BVH, refit, frustum packets), bvh-rebuild,
    /// brute, brute-mt, reference.
    #[arg(long, default_value = "grid-cgt")]
    pub accel: String,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// k in k·n tiles (n = threads).
    #[arg(long, default_value_t = DEFAULT_TILES_PER_THREAD)]
    pub tiles_per_thread: u32,
    /// EXR compression: rle (fast, the default), zip (smallest, slowest), piz, none (fastest
    /// to write, largest). All lossless.
    #[arg(long, default_value = "rle")]
    pub compression: String,
    /// Also write a PNG preview beside each EXR.
    #[arg(long)]
    pub png: bool,
    /// Re-render frames whose output already exists (default: skip them, so reruns resume).
    #[arg(long)]
    pub overwrite: bool,
    /// Render only frames f with f % N == K (`K/N`). Also read from SLURM_ARRAY_TASK_ID with
    /// SLURM_ARRAY_TASK_COUNT, or JOB_COMPLETION_INDEX with DYNRAY_SHARDS.
    #[arg(long)]
    pub shard: Option<String>,
}

fn env_shard() -> Result<Option<(u32, u32)>> {
    let pair = |k: &str, n: &str| -> Option<(String, String)> {
        Some((std::env::var(k).ok()?, std::env::var(n).ok()?))
    };
    let Some((k, n)) = pair("SLURM_ARRAY_TASK_ID", "SLURM_ARRAY_TASK_COUNT")
        .or_else(|| pair("JOB_COMPLETION_INDEX", "DYNRAY_SHARDS"))
    else {
        return Ok(None);
    };
    Ok(Some(
        parse_shard(&format!("{k}/{n}")).context("shard from the environment")?,
    ))
}

struct Job {
    frames: Vec<u32>,
    settings: RenderSettings,
    out: String,
    compression: ExrCompression,
    png: bool,
    overwrite: bool,
}

pub fn run(a: RenderArgs) -> Result<()> {
    // Validate every argument before any work.
    let (width, height) = parse_size(&a.size)?;
    let aovs = Aovs::parse(&a.aov).map_err(|e| anyhow::anyhow!("--aov `{}`: {e}", a.aov))?;
    let kind = AccelKind::parse(&a.accel)?;
    let compression = ExrCompression::parse(&a.compression).map_err(|_| {
        anyhow::anyhow!(
            "--compression `{}`: not one of rle, zip, piz, none",
            a.compression
        )
    })?;
    if !(1..=1000).contains(&a.tiles_per_thread) {
        bail!(
            "--tiles-per-thread {}: must be within 1..=1000",
            a.tiles_per_thread
        );
    }
    if a.threads == Some(0) {
        bail!("--threads 0: need at least one thread");
    }
    let range = a.frames.as_deref().map(parse_frames).transpose()?;
    let shard = match a.shard.as_deref() {
        Some(s) => Some(parse_shard(s)?),
        None => env_shard()?,
    };
    if !a.out.ends_with(".exr") {
        bail!("--out `{}`: the output pattern must end in .exr", a.out);
    }
    let scene = scene_arg::load(&a.scene)?;
    let range = range.unwrap_or(0..scene.frame_count());
    if range.len() > 1 && !a.out.contains('#') {
        bail!(
            "--out `{}`: several frames need a `#` run for the frame number, e.g. out/frame_####.exr",
            a.out
        );
    }
    let frames: Vec<u32> = range
        .filter(|f| shard.is_none_or(|(k, n)| f % n == k))
        .collect();
    let job = Job {
        frames,
        settings: RenderSettings {
            width,
            height,
            tiles_per_thread: a.tiles_per_thread,
            aovs,
        },
        out: a.out,
        compression,
        png: a.png,
        overwrite: a.overwrite,
    };
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(n) = a.threads {
        pool = pool.num_threads(n);
    }
    let pool = pool.build().context("starting the thread pool")?;
    pool.install(|| {
        kind.visit_scene(
            &scene,
            RenderJob {
                scene: &scene,
                job: &job,
            },
        )?
    })
}

struct RenderJob<'a> {
    scene: &'a Scene,
    job: &'a Job,
}

impl AccelVisitor for RenderJob<'_> {
    type Output = Result<()>;
    fn visit<A: Accel + 'static>(self, mut accel: A) -> Result<()> {
        let (scene, job) = (self.scene, self.job);
        let mut frame = scene.frame();
        let mut renderer = Renderer::<A>::new();
        let bar = progress(job.frames.len() as u64);
        let mut written = 0usize;
        let mut skipped = 0usize;
        let start = Instant::now();
        // Frame f+1 is traced while frame f is encoded and written on a writer thread; two films
        // circulate between them, so memory stays at two frames and nothing is allocated per frame.
        let (to_writer, jobs) = std::sync::mpsc::sync_channel::<(PathBuf, Film)>(1);
        let (give_back, returned) = std::sync::mpsc::channel::<Film>();
        give_back.send(Film::default()).ok();
        give_back.send(Film::default()).ok();
        let (png, compression) = (job.png, job.compression);
        std::thread::scope(|scope| -> Result<()> {
            let writer = scope.spawn(move || -> Result<()> {
                for (path, film) in jobs {
                    write_exr_with(&path, &film, compression)?;
                    if png {
                        write_png(&path.with_extension("png"), &film)?;
                    }
                    // The renderer may have stopped (an error); then the film is dropped.
                    give_back.send(film).ok();
                }
                Ok(())
            });
            let traced = (|| -> Result<()> {
                for &f in &job.frames {
                    let path = PathBuf::from(frame_path(&job.out, f));
                    if !job.overwrite && path.exists() {
                        skipped += 1;
                        bar.inc(1);
                        continue;
                    }
                    scene.evaluate(scene.frame_time(f), &mut frame);
                    accel
                        .update(&frame)
                        .with_context(|| format!("frame {f}: updating {}", accel.name()))?;
                    // A closed channel means the writer failed: its error is reported below.
                    let Ok(mut film) = returned.recv() else {
                        return Ok(());
                    };
                    renderer.render(&accel, scene, &frame, &job.settings, &mut film)?;
                    if to_writer.send((path, film)).is_err() {
                        return Ok(());
                    }
                    written += 1;
                    bar.inc(1);
                }
                Ok(())
            })();
            drop(to_writer);
            let wrote = writer
                .join()
                .map_err(|_| anyhow::anyhow!("the EXR writer thread panicked"))?;
            traced.and(wrote)
        })?;
        bar.finish_and_clear();
        eprintln!(
            "dynray: {} frame(s) written, {} already complete, {} ({} triangles, {}) in {:.2} s -> {}",
            written,
            skipped,
            scene.name,
            scene.triangle_count(),
            accel.name(),
            start.elapsed().as_secs_f64(),
            Path::new(&job.out).parent().map_or(".".into(), |p| p.display().to_string())
        );
        Ok(())
    }
}

fn progress(n: u64) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(n);
    if let Ok(style) =
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames {elapsed} eta {eta}")
    {
        bar.set_style(style);
    }
    bar
}
