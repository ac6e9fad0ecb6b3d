//! Traces frames of a built-in scene with one structure and prints the per-frame update and trace
//! time: the smallest loop to profile a structure with `perf` or `valgrind --tool=callgrind`
//! (no reference check, no image output; `dynray bench` is the measured, checked report).
//!
//! `cargo run --release --example trace_frames -- [SCENE] [TRIANGLES] [STRUCTURE] [SIZE] [FRAMES]`
//! e.g. `... -- twister 16000 grid-cgt 1024 4` (SCENE may be a scene file, TRIANGLES then
//! ignored; its own camera or the loader's default); the rayon pool has `RAYON_NUM_THREADS` threads.

use dynray::procedural::Procedural;
use dynray::Scene;
use dynray::{Accel, AccelKind, AccelVisitor};
use dynray::{Aovs, RenderSettings, Renderer, DEFAULT_TILES_PER_THREAD};
use std::time::Instant;

struct Run<'a> {
    scene: &'a Scene,
    size: u32,
    frames: u32,
}

impl AccelVisitor for Run<'_> {
    type Output = dynray::Result<()>;
    fn visit<A: Accel + 'static>(self, mut accel: A) -> Self::Output {
        let settings = RenderSettings {
            width: self.size,
            height: self.size,
            tiles_per_thread: DEFAULT_TILES_PER_THREAD,
            aovs: Aovs::default(),
        };
        let mut frame = self.scene.frame();
        let mut renderer = Renderer::new();
        let mut hits = 0usize;
        for f in 0..self.frames {
            let t = self.scene.frame_time(f);
            self.scene.evaluate(t, &mut frame);
            let t0 = Instant::now();
            accel.update(&frame)?;
            let t1 = Instant::now();
            let camera = self.scene.camera().at(t);
            renderer.trace(&accel, &frame, &camera, &settings)?;
            let t2 = Instant::now();
            hits += renderer.hits_row_major().iter().flatten().count();
            println!(
                "{} frame {f}: update {:.2} ms, trace {:.2} ms",
                accel.name(),
                (t1 - t0).as_secs_f64() * 1e3,
                (t2 - t1).as_secs_f64() * 1e3
            );
        }
        println!("{hits} hits in {} frames", self.frames);
        // Non-zero only with `--features stats`.
        let c = renderer.take_counters();
        if c.rays > 0 {
            println!("per ray (all frames): {c:?}");
        }
        Ok(())
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or_else(|| "twister".into());
    let tris: usize = args.next().map_or(Ok(16_000), |s| s.parse())?;
    let kind = AccelKind::parse(&args.next().unwrap_or_else(|| "grid-cgt".into()))?;
    let size: u32 = args.next().map_or(Ok(1024), |s| s.parse())?;
    let frames: u32 = args.next().map_or(Ok(4), |s| s.parse())?;
    let scene = match Procedural::from_name(&name) {
        Some(p) => p.build(tris, 1)?,
        // A scene file (glTF, OBJ or an OBJ sequence folder); TRIANGLES is ignored.
        None => dynray::io::load_scene(&name, &dynray::io::LoadOptions::default())?,
    };
    kind.visit(
        &scene,
        Run {
            scene: &scene,
            size,
            frames,
        },
    )??;
    Ok(())
}
