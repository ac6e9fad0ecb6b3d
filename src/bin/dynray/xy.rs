//! `dynray bench --shade full`: the lecture notes' two frame rates per structure, "X" (ray casting
//! only: update + camera rays) and "Y" (update + camera rays + shading + one shadow ray per hit
//! and light, [`Renderer::render_full`]), measured in one loop over the same frames after one
//! untimed warm-up frame, with the shadow rays' throughput
//! `shadow Mrays/s = shadow rays / (shadow seconds / threads)`, the shadow seconds being the time
//! the threads spent gathering and tracing them ([`Renderer::shadow_seconds`], summed over
//! threads). Our structures trace shadow rays as closest-hit tiles from the light under the exact
//! rule; Embree's rows call its occlusion query (`rtcOccluded16` on 4×4 blocks, `rtcOccluded1`
//! for the one-ray rows).

use crate::bench::Prepared;
use anyhow::{Context, Result};
use dynray::{Accel, AccelVisitor};
use dynray::{Film, RenderSettings, Renderer, Shading};
use std::fmt::Write as _;
use std::time::Instant;

/// One structure's X and Y figures (means per frame).
#[derive(Clone, Debug)]
pub struct XyRow {
    pub structure: String,
    pub update_ms: f64,
    /// Camera rays only.
    pub trace_x_ms: f64,
    /// Camera rays, shadow rays and shading.
    pub trace_y_ms: f64,
    pub shadow_rays: u64,
    /// Thread-seconds per frame spent on the shadow rays.
    pub shadow_s: f64,
    /// Threads of the pool.
    pub threads: usize,
}

impl XyRow {
    pub fn x_fps(&self) -> f64 {
        1e3 / (self.update_ms + self.trace_x_ms)
    }
    pub fn y_fps(&self) -> f64 {
        1e3 / (self.update_ms + self.trace_y_ms)
    }
    pub fn shadow_mrays(&self) -> Option<f64> {
        let wall = self.shadow_s / self.threads.max(1) as f64;
        (wall > 0.0 && self.shadow_rays > 0).then(|| self.shadow_rays as f64 / wall * 1e-6)
    }
}

struct RunXy<'a> {
    p: &'a Prepared,
    settings: RenderSettings,
    name: &'static str,
}

impl AccelVisitor for RunXy<'_> {
    type Output = Result<XyRow>;
    fn visit<A: Accel + 'static>(self, mut accel: A) -> Result<XyRow> {
        let scene = &self.p.scene;
        let mut frame = scene.frame();
        let mut r = Renderer::<A>::new();
        let mut film = Film::default();
        let shading = Shading::default();
        let frames = &self.p.config.frames;
        let (mut update, mut x, mut y, mut rays, mut shadow_s) = (0.0, 0.0, 0.0, 0u64, 0.0);
        for (i, &f) in std::iter::once(&frames[0]).chain(frames).enumerate() {
            scene.evaluate(scene.frame_time(f), &mut frame);
            let t0 = Instant::now();
            accel.update(&frame)?;
            let t1 = Instant::now();
            let camera = scene.camera().at(frame.time());
            r.trace(&accel, &frame, &camera, &self.settings)?;
            let t2 = Instant::now();
            r.render_full(&accel, scene, &frame, &self.settings, &shading, &mut film)?;
            let t3 = Instant::now();
            if i > 0 {
                update += (t1 - t0).as_secs_f64() * 1e3;
                x += (t2 - t1).as_secs_f64() * 1e3;
                y += (t3 - t2).as_secs_f64() * 1e3;
                rays += r.shadow_rays();
                shadow_s += r.shadow_seconds();
            }
        }
        let n = frames.len().max(1) as f64;
        Ok(XyRow {
            structure: self.name.to_string(),
            update_ms: update / n,
            trace_x_ms: x / n,
            trace_y_ms: y / n,
            shadow_rays: rays / n as u64,
            shadow_s: shadow_s / n,
            threads: rayon::current_num_threads(),
        })
    }
}

/// X and Y of every structure of `p` on a pool of `threads`.
pub fn measure(p: &Prepared, threads: Option<usize>) -> Result<Vec<XyRow>> {
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        pool = pool.num_threads(n);
    }
    let pool = pool.build().context("starting the thread pool")?;
    let settings = RenderSettings {
        width: p.config.width,
        height: p.config.height,
        tiles_per_thread: p.config.tiles_per_thread,
        aovs: Default::default(),
    };
    let mut rows = Vec::new();
    for &kind in &p.kinds {
        if dynray::report::is_brute_force(kind) {
            continue;
        }
        let row = pool.install(|| {
            kind.visit(
                &p.scene,
                RunXy {
                    p,
                    settings,
                    name: kind.name(),
                },
            )
        })??;
        rows.push(row);
    }
    Ok(rows)
}

/// The X/Y table as Markdown.
pub fn markdown(rows: &[XyRow]) -> String {
    let mut s = String::from(
        "| structure | X fps (ray cast) | Y fps (+ shade + shadows) | Y / X | shadow rays | shadow Mrays/s |\n|---|---:|---:|---:|---:|---:|\n",
    );
    for r in rows {
        let _ = writeln!(
            s,
            "| `{}` | {:.1} | {:.1} | {:.2} | {} | {} |",
            r.structure,
            r.x_fps(),
            r.y_fps(),
            r.y_fps() / r.x_fps(),
            r.shadow_rays,
            r.shadow_mrays()
                .map_or_else(|| "–".to_string(), |m| format!("{m:.1}"))
        );
    }
    s
}

/// The best X/Y pair of the rows: the structure with the fastest Y.
pub fn best(rows: &[XyRow]) -> Option<&XyRow> {
    rows.iter()
        .filter(|r| !r.structure.starts_with("embree") && !r.structure.starts_with("obvhs"))
        .max_by(|a, b| a.y_fps().total_cmp(&b.y_fps()))
}
