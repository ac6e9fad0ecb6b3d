//! `dynray export`: the posed triangles of each frame as an OBJ file, in dynray's triangle order
//! (so `tri_id` in an EXR names face `tri_id + 1` of the OBJ), with every coordinate written in
//! the shortest decimal that reads back to the same f32 (Rust's `Display` for `f32`), so other
//! tools can check dynray's animation evaluation and users can bake an animation into an OBJ
//! sequence.

use crate::args::{frame_path, parse_frames};
use crate::scene_arg::{self, SceneArgs};
use anyhow::{bail, Context, Result};
use dynray::{Frame, Scene};
use std::io::Write as _;
use std::path::Path;

#[derive(clap::Args, Debug)]
pub struct ExportArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Frames to export: `A..B` (B excluded), `A..=B`, or one frame `A`. Default: every frame.
    #[arg(long)]
    pub frames: Option<String>,
    /// Output path pattern; the last `#` run becomes the zero-padded frame number.
    #[arg(long, default_value = "posed_####.obj")]
    pub out: String,
}

/// Writes `frame` as OBJ text: all vertices, then one `o` group per mesh with its faces
/// (1-based indices) in triangle order.
pub fn write_obj(w: &mut impl std::io::Write, scene: &Scene, frame: &Frame) -> std::io::Result<()> {
    writeln!(
        w,
        "# dynray export: `{}`, t = {} s, {} vertices, {} triangles in dynray's order (face k = tri_id k - 1)",
        scene.name(),
        frame.time(),
        frame.positions().len(),
        frame.triangles().len()
    )?;
    for p in frame.positions() {
        writeln!(w, "v {} {} {}", p.x, p.y, p.z)?;
    }
    let mut mesh = None;
    for (i, t) in frame.triangles().iter().enumerate() {
        let m = frame.mesh_of(i as u32);
        if mesh != Some(m) {
            mesh = Some(m);
            let name = scene
                .meshes()
                .get(m as usize)
                .map_or("", |x| x.name.as_str());
            let name: String = name
                .chars()
                .map(|c| if c.is_whitespace() { '_' } else { c })
                .collect();
            writeln!(w, "o mesh{m}_{name}")?;
        }
        writeln!(w, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1)?;
    }
    Ok(())
}

pub fn run(a: ExportArgs) -> Result<()> {
    let range = a.frames.as_deref().map(parse_frames).transpose()?;
    if !a.out.ends_with(".obj") {
        bail!("--out `{}`: the output pattern must end in .obj", a.out);
    }
    let scene = scene_arg::load(&a.scene)?;
    let last = scene.frame_count().max(1);
    let range = range.unwrap_or(0..last);
    if range.end > last {
        bail!(
            "--frames {}: the scene has frames 0..{last} only",
            a.frames.as_deref().unwrap_or("")
        );
    }
    if range.len() > 1 && !a.out.contains('#') {
        bail!(
            "--out `{}`: several frames need a `#` run for the frame number, e.g. posed_####.obj",
            a.out
        );
    }
    let mut frame = scene.frame();
    let mut text = Vec::new();
    for f in range {
        scene.evaluate(scene.frame_time(f), &mut frame);
        text.clear();
        write_obj(&mut text, &scene, &frame).context("formatting the OBJ")?;
        let path = frame_path(&a.out, f);
        let path = Path::new(&path);
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("creating the folder {}", dir.display()))?;
        }
        std::fs::File::create(path)
            .and_then(|mut file| file.write_all(&text))
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
