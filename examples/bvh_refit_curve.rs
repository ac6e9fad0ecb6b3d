//! The BVH's SAH cost over a clip when only refitted (topology of frame 0), against a fresh
//! build of every frame, with the trace time of both trees: the measurement behind
//! `DEFAULT_REBUILD_RATIO` (docs/bvh.md).
//!
//! `cargo run --release --example bvh_refit_curve -- SCENE [FRAMES] [SIZE]` (SCENE: a scene file
//! or folder, or a built-in scene name); prints one CSV line per frame:
//! `frame,refit_cost,fresh_cost,ratio,build_ms,refit_ms,trace_refit_ms,trace_fresh_ms`.

use dynray::procedural::Procedural;
use dynray::{Accel, BvhAccel, BvhMode};
use dynray::{Aovs, RenderSettings, Renderer, DEFAULT_TILES_PER_THREAD};
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or_else(|| "twister".into());
    let scene = match Procedural::from_name(&name) {
        Some(p) => p.build(100_000, 1)?,
        None => dynray::io::load_scene(&name, &dynray::io::LoadOptions::default())?,
    };
    let frames: u32 = args
        .next()
        .map_or(Ok(scene.frame_count().max(1)), |s| s.parse())?;
    let size: u32 = args.next().map_or(Ok(256), |s| s.parse())?;
    let settings = RenderSettings {
        width: size,
        height: size,
        tiles_per_thread: DEFAULT_TILES_PER_THREAD,
        aovs: Aovs::default(),
    };
    let mut frame = scene.frame();
    let mut refit = BvhAccel::new(BvhMode::Refit);
    refit.rebuild_ratio = f32::INFINITY;
    let mut fresh = BvhAccel::new(BvhMode::Rebuild);
    let mut r1 = Renderer::new();
    let mut r2 = Renderer::new();
    println!("frame,refit_cost,fresh_cost,ratio,build_ms,refit_ms,trace_refit_ms,trace_fresh_ms");
    for f in 0..frames {
        let t = scene.frame_time(f);
        scene.evaluate(t, &mut frame);
        let cam = scene.camera().at(t);
        let t0 = Instant::now();
        refit.update(&frame)?;
        let t1 = Instant::now();
        fresh.update(&frame)?;
        let t2 = Instant::now();
        // Twice each, the second timed (warm caches for both).
        r1.trace(&refit, &frame, &cam, &settings)?;
        let t3 = Instant::now();
        r1.trace(&refit, &frame, &cam, &settings)?;
        let t4 = Instant::now();
        r2.trace(&fresh, &frame, &cam, &settings)?;
        let t5 = Instant::now();
        r2.trace(&fresh, &frame, &cam, &settings)?;
        let t6 = Instant::now();
        let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
        let (rc, fc) = (refit.bvh.sah_cost(), fresh.bvh.sah_cost());
        println!(
            "{f},{rc:.3},{fc:.3},{:.3},{:.2},{:.2},{:.2},{:.2}",
            rc / fc,
            ms(t1, t2),
            ms(t0, t1),
            ms(t3, t4),
            ms(t5, t6)
        );
    }
    Ok(())
}
