//! Renders one frame of a procedural scene with the f32 brute force and writes an EXR and a PNG.
//!
//! `cargo run --release --example render_frame -- [wave|marbles|twister|explode] [OUT_DIR]`

use dynray::io::exr::{write_exr, write_png};
use dynray::procedural::Procedural;
use dynray::BruteF32;
use dynray::{render_frame, Aovs, RenderSettings};
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or_else(|| "wave".into());
    let out = PathBuf::from(args.next().unwrap_or_else(|| "out".into()));
    let scene = Procedural::from_name(&name)
        .ok_or_else(|| format!("unknown scene `{name}`"))?
        .build(4_000, 1)?;
    let settings = RenderSettings {
        width: 256,
        height: 256,
        tiles_per_thread: 16,
        aovs: Aovs::ALL,
    };
    let film = render_frame(&mut BruteF32::default(), &scene, 1.0, &settings)?;
    write_exr(&out.join(format!("{name}.exr")), &film)?;
    write_png(&out.join(format!("{name}.png")), &film)?;
    println!("wrote {}/{name}.exr and .png", out.display());
    Ok(())
}
