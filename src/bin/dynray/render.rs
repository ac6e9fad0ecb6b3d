//! `dynray render`: frames to EXR (plus optional PNG previews), resumable and shardable.

use crate::args::{frame_path, parse_frames, parse_shard, parse_size};
use crate::scene_arg::{self, SceneArgs};
use anyhow::{bail, Context, Result};
use dynray::io::exr::{
    channel_names, check_exr, check_png, write_exr_with, write_png, ExrCompression,
};
use dynray::Scene;
use dynray::{Accel, AccelKind, AccelVisitor};
use dynray::{Aovs, Film, RenderSettings, Renderer, ShadeMode, Shading, DEFAULT_TILES_PER_THREAD};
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
    /// Channels: comma-separated color, z, normal, tri, mesh, albedo, shading_normal,
    /// visibility, uv (or all).
    #[arg(long, default_value = "color,z")]
    pub aov: String,
    /// Shading: `full` (the file's materials and textures, smooth normals, the file's lights or
    /// the key light, hard shadows: what a renderer is expected to show) or `eye` (eye-light shading of the geometric normal, no shadow rays:
    /// ray casting only, the fastest).
    #[arg(long, default_value = "full")]
    pub shade: String,
    /// Acceleration structure (`dynray bench --help` and README list them): auto (per part by
    /// motion class, the plan `dynray info` prints), grid-cgt (per-frame grid, coherent grid
    /// traversal), grid, kdtree, kdtree-packet, kdtree-frustum, spacetime,
    /// obvhs-rebuild, obvhs-refit, obvhs-cwbvh, bvh (our 4-wide BVH: refit, rebuild on SAH
    /// growth, frustum packets), bvh-rebuild, brute, brute-mt, reference.
    #[arg(long, default_value = "auto")]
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
    /// Render only frames f with f % N == K (`K/N`). Also read from a Slurm array
    /// (SLURM_ARRAY_TASK_ID with SLURM_ARRAY_TASK_MIN/MAX/STEP: any start, any step) or a
    /// Kubernetes Indexed Job (JOB_COMPLETION_INDEX with DYNRAY_SHARDS = its completions).
    #[arg(long)]
    pub shard: Option<String>,
    /// Memory budget, e.g. 8G or 512M (default: 3/4 of the machine's RAM). The film and every
    /// structure estimate their size first and stop with a clear error past it.
    #[arg(long)]
    pub max_memory: Option<String>,
}

/// Frames a clip may plan without `--frames`.
const MAX_IMPLICIT_FRAMES: u64 = 10_000;

/// `--threads` beyond this many per core are capped (they only add contention).
const MAX_THREADS_PER_CORE: usize = 4;

/// Coordinates beyond this magnitude are refused: the watertight test forms products of three
/// coordinate differences, which overflow f32 (3.4e38) from about 7e12 on.
const MAX_COORDINATE: f32 = 1e12;

fn env_shard() -> Result<Option<(u32, u32)>> {
    shard_from_env(|k| std::env::var(k).ok())
}

/// The shard `(K, N)` a scheduler's variables give (`var` reads one):
/// - a Slurm job array: `K = (ID − MIN) / STEP`, `N = (MAX − MIN) / STEP + 1`, so arrays that
///   start anywhere and step by any amount cover every frame once (`SLURM_ARRAY_TASK_COUNT`,
///   when set, must agree: a list like `--array=1,4,9` is refused);
/// - a Kubernetes Indexed Job: `K = JOB_COMPLETION_INDEX`, `N = DYNRAY_SHARDS` (the Job's
///   `completions`, which Kubernetes does not export), required.
pub(crate) fn shard_from_env(var: impl Fn(&str) -> Option<String>) -> Result<Option<(u32, u32)>> {
    let num = |name: &str| -> Result<Option<u64>> {
        var(name)
            .map(|v| {
                v.trim()
                    .parse::<u64>()
                    .with_context(|| format!("{name}=`{v}` is not a whole number"))
            })
            .transpose()
    };
    if let Some(id) = num("SLURM_ARRAY_TASK_ID")? {
        let (Some(min), Some(max)) = (num("SLURM_ARRAY_TASK_MIN")?, num("SLURM_ARRAY_TASK_MAX")?)
        else {
            bail!(
                "SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_MIN/MAX are not: \
                 pass --shard K/N instead"
            );
        };
        let step = num("SLURM_ARRAY_TASK_STEP")?.unwrap_or(1).max(1);
        if !(min..=max).contains(&id) || (id - min) % step != 0 {
            bail!(
                "SLURM_ARRAY_TASK_ID {id} is not in the array {min}-{max}:{step} \
                 (SLURM_ARRAY_TASK_MIN/MAX/STEP)"
            );
        }
        let n = (max - min) / step + 1;
        if let Some(count) = num("SLURM_ARRAY_TASK_COUNT")? {
            if count != n {
                bail!(
                    "the Slurm array {min}-{max}:{step} has {n} steps but \
                     SLURM_ARRAY_TASK_COUNT is {count}: use a range (--array=A-B[:S]) \
                     or pass --shard K/N"
                );
            }
        }
        let k = (id - min) / step;
        let n = u32::try_from(n).context("the Slurm array has too many tasks")?;
        return Ok(Some((k as u32, n)));
    }
    if let Some(index) = var("JOB_COMPLETION_INDEX") {
        let Some(n) = var("DYNRAY_SHARDS") else {
            bail!(
                "JOB_COMPLETION_INDEX={index} is set (a Kubernetes Indexed Job) but DYNRAY_SHARDS \
                 is not: set DYNRAY_SHARDS to the Job's completions, or pass --shard K/N"
            );
        };
        return Ok(Some(
            parse_shard(&format!("{index}/{n}"))
                .context("shard from JOB_COMPLETION_INDEX / DYNRAY_SHARDS")?,
        ));
    }
    Ok(None)
}

/// The number of threads to use: `--threads`, capped at [`MAX_THREADS_PER_CORE`] per core.
fn thread_count(asked: Option<usize>) -> Result<Option<usize>> {
    let Some(n) = asked else { return Ok(None) };
    if n == 0 {
        bail!("--threads 0: need at least one thread");
    }
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    let cap = cores * MAX_THREADS_PER_CORE;
    if n > cap {
        eprintln!(
            "dynray: --threads {n} capped to {cap} ({MAX_THREADS_PER_CORE} per core, {cores} cores)"
        );
        return Ok(Some(cap));
    }
    Ok(Some(n))
}

/// Checks the films (two circulate), the encoded file and the PNG against the budget.
fn check_film_budget(width: u32, height: u32, aovs: &Aovs, png: bool) -> Result<()> {
    let film = Film::estimate_bytes(width, height, aovs);
    let png_bytes = if png {
        width as u64 * height as u64 * 8
    } else {
        0
    };
    let total = film * 3 + png_bytes;
    dynray::budget::check(
        || {
            format!(
                "a {width}x{height} film with {} channel(s)",
                channel_names(aovs).len()
            )
        },
        total,
    )?;
    Ok(())
}

/// The frame range a clip plans without `--frames`, refused past [`MAX_IMPLICIT_FRAMES`].
fn implicit_range(scene: &Scene) -> Result<std::ops::Range<u32>> {
    let (t0, t1) = scene.time_range();
    let frames = ((t1 as f64 - t0 as f64) * scene.fps() as f64).floor() + 1.0;
    if !frames.is_finite() || frames > MAX_IMPLICIT_FRAMES as f64 {
        bail!(
            "{}: the animation lasts {:.6} s, {} frames at {} fps; more than {MAX_IMPLICIT_FRAMES} \
             frames need an explicit --frames A..B",
            scene.name(),
            t1 - t0,
            frames,
            scene.fps()
        );
    }
    Ok(0..frames.max(1.0) as u32)
}

/// Refuses a frame with a coordinate beyond [`MAX_COORDINATE`] (where f32 tests overflow).
fn check_coordinates(scene: &Scene, frame: &dynray::Frame, f: u32) -> Result<()> {
    let big = frame
        .positions()
        .iter()
        .map(|p| p.abs().max_element())
        .fold(0.0f32, f32::max);
    if big > MAX_COORDINATE {
        bail!(
            "{}: frame {f} has a coordinate of magnitude {big:e}, beyond the {MAX_COORDINATE:e} \
             that exact f32 ray tests allow; rescale the scene",
            scene.name()
        );
    }
    Ok(())
}

struct Job {
    frames: Vec<u32>,
    settings: RenderSettings,
    shade: ShadeMode,
    out: String,
    compression: ExrCompression,
    png: bool,
    overwrite: bool,
}

impl Job {
    /// The outputs of frame `f`: the EXR, and the PNG with `--png`.
    fn outputs(&self, f: u32) -> (PathBuf, Option<PathBuf>) {
        let exr = PathBuf::from(frame_path(&self.out, f));
        let png = self.png.then(|| exr.with_extension("png"));
        (exr, png)
    }

    /// Whether frame `f` is complete: every output parses as this job's (see `check_exr`).
    fn complete(&self, f: u32) -> Result<(), String> {
        let (exr, png) = self.outputs(f);
        let s = &self.settings;
        check_exr(&exr, s.width, s.height, &s.aovs)
            .map_err(|e| format!("{}: {e}", exr.display()))?;
        if let Some(png) = png {
            check_png(&png, s.width, s.height).map_err(|e| format!("{}: {e}", png.display()))?;
        }
        Ok(())
    }
}

pub fn run(a: RenderArgs) -> Result<()> {
    // Validate every argument before any work.
    let (width, height) = parse_size(&a.size)?;
    let aovs = Aovs::parse(&a.aov).map_err(|e| anyhow::anyhow!("--aov `{}`: {e}", a.aov))?;
    let kind = AccelKind::parse(&a.accel)?;
    let shade = ShadeMode::parse(&a.shade)
        .map_err(|_| anyhow::anyhow!("--shade `{}`: not one of full, eye", a.shade))?;
    let compression = ExrCompression::parse(&a.compression).map_err(|_| {
        anyhow::anyhow!(
            "--compression `{}`: not one of rle, zip, piz, none",
            a.compression
        )
    })?;
    if a.png && !aovs.color {
        bail!(
            "--png needs the color channel (--aov `{}` has none): add color to --aov",
            a.aov
        );
    }
    if let Some(m) = &a.max_memory {
        let bytes = dynray::budget::parse_bytes(m)
            .with_context(|| format!("--max-memory `{m}`: expected a size such as 8G or 512M"))?;
        dynray::budget::set_max_memory(bytes);
    }
    check_film_budget(width, height, &aovs, a.png)?;
    if !(1..=1000).contains(&a.tiles_per_thread) {
        bail!(
            "--tiles-per-thread {}: must be within 1..=1000",
            a.tiles_per_thread
        );
    }
    let threads = thread_count(a.threads)?;
    let range = a.frames.as_deref().map(parse_frames).transpose()?;
    let shard = match a.shard.as_deref() {
        Some(s) => Some(parse_shard(s)?),
        None => env_shard()?,
    };
    if !a.out.ends_with(".exr") {
        bail!("--out `{}`: the output pattern must end in .exr", a.out);
    }
    let loaded = scene_arg::load_scene(&a.scene)?;
    let range = match range {
        Some(r) => r,
        None => implicit_range(&loaded.scene)?,
    };
    let (scene, _) = loaded.frame(a.scene.fit, range.clone(), width, height);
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
        shade,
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
    let all: Vec<PathBuf> = job
        .frames
        .iter()
        .flat_map(|&f| {
            let (e, p) = job.outputs(f);
            std::iter::once(e).chain(p)
        })
        .collect();
    let cleaned = dynray::io::clean_stale_temps(&all);
    if cleaned > 0 {
        eprintln!("dynray: removed {cleaned} temporary file(s) left by runs that died");
    }
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        pool = pool.num_threads(n);
    }
    let pool = pool.build().context("starting the thread pool")?;
    pool.install(|| {
        kind.visit(
            &scene,
            RenderJob {
                scene: &scene,
                job: &job,
            },
        )
        .with_context(|| format!("{}: building {}", scene.name(), kind.name()))?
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
        let mut redone = 0usize;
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
                    if !job.overwrite {
                        match job.complete(f) {
                            Ok(()) => {
                                skipped += 1;
                                bar.inc(1);
                                continue;
                            }
                            Err(_) if !path.exists() => {}
                            Err(_) => redone += 1,
                        }
                    }
                    scene.evaluate(scene.frame_time(f), &mut frame);
                    check_coordinates(scene, &frame, f)?;
                    accel.update(&frame).with_context(|| {
                        format!("{}: frame {f}: updating {}", scene.name(), accel.name())
                    })?;
                    // A closed channel means the writer failed: its error is reported below.
                    let Ok(mut film) = returned.recv() else {
                        return Ok(());
                    };
                    match job.shade {
                        ShadeMode::Eye => {
                            renderer.render(&accel, scene, &frame, &job.settings, &mut film)?
                        }
                        _ => renderer.render_full(
                            &accel,
                            scene,
                            &frame,
                            &job.settings,
                            &Shading::default(),
                            &mut film,
                        )?,
                    }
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
            "dynray: {} frame(s) written, {} already complete{}, {} ({} triangles, {}) in {:.2} s \
             -> {}",
            written,
            skipped,
            if redone > 0 {
                format!(" ({redone} incomplete frame(s) found and re-rendered)")
            } else {
                String::new()
            },
            scene.name(),
            scene.triangle_count(),
            accel.name(),
            start.elapsed().as_secs_f64(),
            Path::new(&job.out)
                .parent()
                .filter(|p| !p.as_os_str().is_empty())
                .map_or(".".into(), |p| p.display().to_string())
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
