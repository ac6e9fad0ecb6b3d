//! The space-time kd-tree's time-segment knob (`SpaceTimeParams::segment_frames`): for each
//! segment length, preprocessing time, clusters, memory and the mean update and trace time over
//! frames spread across the animation (so every segment is used).
//!
//! `cargo run --release --example st_segments -- [SCENE] [TRIANGLES] [SIZE] [S,S,...] [STRIDE]`
//! e.g. `... -- wave 16000 1024 0,1,2,4,8 6` traces frames 0, 6, 12, … (`RAYON_NUM_THREADS`
//! threads); `0` is one structure for the whole animation.

use dynray::procedural::Procedural;
use dynray::{Accel, SpaceTimeKd, SpaceTimeParams};
use dynray::{Aovs, RenderSettings, Renderer, DEFAULT_TILES_PER_THREAD};
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or_else(|| "wave".into());
    let tris: usize = args.next().map_or(Ok(16_000), |s| s.parse())?;
    let size: u32 = args.next().map_or(Ok(1024), |s| s.parse())?;
    let segs: Vec<usize> = args
        .next()
        .unwrap_or_else(|| "0,1,2,4,8,16".into())
        .split(',')
        .map(str::parse)
        .collect::<Result<_, _>>()?;
    let stride: usize = args.next().map_or(Ok(6), |s| s.parse())?;
    let scene = Procedural::from_name(&name)
        .ok_or_else(|| format!("unknown scene `{name}`"))?
        .build(tris, 1)?;
    let settings = RenderSettings {
        width: size,
        height: size,
        tiles_per_thread: DEFAULT_TILES_PER_THREAD,
        aovs: Aovs::default(),
    };
    println!("| S | segments | clusters | prep s | memory MB | update ms | trace ms |");
    println!("|---:|---:|---:|---:|---:|---:|---:|");
    for s in segs {
        let params = SpaceTimeParams {
            segment_frames: s,
            ..SpaceTimeParams::default()
        };
        let t0 = Instant::now();
        let mut st = SpaceTimeKd::build(&scene, params)?;
        let prep = t0.elapsed().as_secs_f64();
        let mut frame = scene.frame();
        let mut renderer = Renderer::new();
        let (mut up, mut tr, mut n) = (0.0, 0.0, 0);
        for f in (0..scene.frame_count()).step_by(stride.max(1)) {
            let t = scene.frame_time(f);
            scene.evaluate(t, &mut frame);
            let a = Instant::now();
            st.update(&frame)?;
            let b = Instant::now();
            renderer.trace(&st, &frame, &scene.camera().at(t), &settings)?;
            up += (b - a).as_secs_f64();
            tr += b.elapsed().as_secs_f64();
            n += 1;
        }
        println!(
            "| {s} | {} | {} | {prep:.2} | {:.1} | {:.3} | {:.1} |",
            st.segments().len().max(1),
            st.cluster_count(),
            st.memory_bytes() as f64 / 1e6,
            up * 1e3 / n as f64,
            tr * 1e3 / n as f64
        );
    }
    Ok(())
}
