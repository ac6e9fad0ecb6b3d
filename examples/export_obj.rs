//! Writes frames of a procedural scene as a numbered OBJ sequence (`frame_0000.obj`, ...), the
//! kind of input `dynray` reads back as an animation. This is how `assets/` is populated: only
//! scenes the project generates itself.
//!
//! `cargo run --release --example export_obj -- wave 2000 8 assets/wave_seq`

use dynray::procedural::Procedural;
use std::io::Write;
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or_else(|| "wave".into());
    let tris: usize = args.next().map_or(Ok(2_000), |s| s.parse())?;
    let frames: u32 = args.next().map_or(Ok(8), |s| s.parse())?;
    let dir = PathBuf::from(args.next().unwrap_or_else(|| format!("assets/{name}_seq")));
    let scene = Procedural::from_name(&name)
        .ok_or_else(|| format!("unknown scene `{name}`"))?
        .build(tris, 1)?;
    std::fs::create_dir_all(&dir)?;
    let mut frame = scene.frame();
    for f in 0..frames {
        scene.evaluate(scene.frame_time(f), &mut frame);
        let path = dir.join(format!("frame_{f:04}.obj"));
        let mut w = std::io::BufWriter::new(std::fs::File::create(&path)?);
        writeln!(
            w,
            "# dynray procedural scene `{name}`, frame {f}, t = {}",
            frame.time()
        )?;
        for p in frame.positions() {
            writeln!(w, "v {} {} {}", p.x, p.y, p.z)?;
        }
        for t in frame.triangles().iter() {
            writeln!(w, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1)?;
        }
    }
    println!(
        "wrote {frames} frames of {name} ({} triangles) to {}",
        scene.triangle_count(),
        dir.display()
    );
    Ok(())
}
