//! `dynray info SCENE`: what a scene holds and how it moves.

use crate::scene_arg::{self, SceneArgs};
use anyhow::Result;
use dynray::io::LoadInfo;
use dynray::{MotionKind, Scene};
use std::fmt::Write as _;
use std::path::Path;

#[derive(clap::Args, Debug)]
pub struct InfoArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Times sampled over the animation for its bounds.
    #[arg(long, default_value_t = 33)]
    pub samples: u32,
    /// List every mesh (default: the first 16).
    #[arg(long)]
    pub all_meshes: bool,
}

fn motion_text(m: MotionKind) -> &'static str {
    match m {
        MotionKind::Static => "static",
        MotionKind::Rigid => "rigid nodes",
        MotionKind::Deforming => "skinned or morphed deformation",
        MotionKind::Incoherent => "arbitrary per-vertex",
        MotionKind::Skinned => "skinned deformation",
        MotionKind::Morph => "morph target deformation",
        _ => "other motion",
    }
}

/// The report `dynray info` prints.
pub fn report(scene: &Scene, info: &LoadInfo, samples: u32, all_meshes: bool) -> String {
    let mut s = String::new();
    let nv = scene.animation().vertex_count();
    let _ = writeln!(
        s,
        "scene       {}{}",
        scene.name(),
        if info.format.is_empty() {
            String::new()
        } else {
            format!(" ({})", info.format)
        }
    );
    let _ = writeln!(s, "meshes      {}", scene.meshes().len());
    let shown = if all_meshes { usize::MAX } else { 16 };
    let _ = writeln!(
        s,
        "  (in triangle-id order: glTF meshes follow the scene's node traversal, depth first)"
    );
    for (i, m) in scene.meshes().iter().enumerate().take(shown) {
        let mm = scene.mesh_motion(i);
        let _ = writeln!(
            s,
            "  {:<40} {:>8} triangles {:>8} vertices  {:<10} shape {}",
            m.name,
            m.tris.len(),
            m.verts.len(),
            mm.kind.name(),
            mm.shape
        );
    }
    if scene.meshes().len() > shown {
        let _ = writeln!(s, "  ... and {} more", scene.meshes().len() - shown);
    }
    let _ = write!(s, "triangles   {}", scene.triangle_count());
    if info.document_triangles != 0 && info.document_triangles != scene.triangle_count() {
        let _ = write!(s, " (file meshes: {})", info.document_triangles);
    }
    let _ = writeln!(s);
    let _ = writeln!(s, "vertices    {nv}");
    let _ = writeln!(s, "joints      {} ({} skins)", info.joints, info.skins);
    let _ = writeln!(s, "morph       {} targets", info.morph_targets);
    let nm = scene.meshes().len();
    let filed = scene
        .animation()
        .normal_meshes()
        .map_or(0, |f| f.iter().take(nm).filter(|&&b| b).count());
    let _ = writeln!(
        s,
        "normals     {filed} of {nm} meshes from the file, {} computed (area-weighted)",
        nm - filed
    );
    if let Some(n) = info.frames {
        let _ = writeln!(s, "files       {n} OBJ frames");
    }
    if info.clips.is_empty() {
        let _ = writeln!(s, "clips       none");
    } else {
        let _ = writeln!(s, "clips       {}", info.clips.len());
        for (i, c) in info.clips.iter().enumerate() {
            let _ = writeln!(
                s,
                "  {}{i:>3} {:<30} {:>9.3} s {:>4} channels",
                if info.clip == Some(i) { "*" } else { " " },
                c.name,
                c.duration,
                c.channels
            );
        }
    }
    let _ = writeln!(
        s,
        "time        {:.3} .. {:.3} s at {} fps ({} frames)",
        scene.time_range().0,
        scene.time_range().1,
        scene.fps(),
        scene.frame_count()
    );
    let mut frame = scene.frame();
    let first = frame.bounds();
    let n = samples.max(1);
    let mut all = first;
    let mut changes = false;
    for i in 0..n {
        let t = if n == 1 {
            scene.time_range().0
        } else {
            scene.time_range().0
                + (scene.time_range().1 - scene.time_range().0) * i as f32 / (n - 1) as f32
        };
        scene.evaluate(t, &mut frame);
        let b = frame.bounds();
        changes |= b.min != first.min || b.max != first.max;
        all = all.union(b);
    }
    if all.is_valid() {
        let _ = writeln!(
            s,
            "bounds      [{:.4}, {:.4}, {:.4}] .. [{:.4}, {:.4}, {:.4}] over {n} times{}",
            all.min.x,
            all.min.y,
            all.min.z,
            all.max.x,
            all.max.y,
            all.max.z,
            if changes { ", changing" } else { ", constant" }
        );
    } else {
        let _ = writeln!(s, "bounds      empty");
    }
    let _ = writeln!(s, "motion      {}", motion_text(scene.animation().motion()));
    for (k, meshes, tris) in scene.motion_counts() {
        let _ = writeln!(
            s,
            "  {:<10} {meshes:>5} meshes {tris:>9} triangles",
            k.name()
        );
    }
    s.push_str(&dynray::Plan::for_scene(scene).describe());
    s.push_str(&dynray::Plan::split(scene).describe_as("two-level"));
    s.push_str(&appearance_text(scene.appearance()));
    if !scene.lights().is_empty() {
        let list: Vec<String> = scene
            .lights()
            .iter()
            .map(|l| {
                let kind = match l.source.kind {
                    dynray::PunctualKind::Point => "point",
                    dynray::PunctualKind::Spot { .. } => "spot",
                    _ => "directional",
                };
                format!("{kind} `{}`", l.name)
            })
            .collect();
        let _ = writeln!(s, "lights      {} (KHR_lights_punctual)", list.join(", "));
    }
    let cam = scene.camera().at(scene.time_range().0);
    let _ = writeln!(
        s,
        "camera      {}{}",
        camera_kind(&cam),
        if info.file_camera {
            " (the file's first camera)"
        } else {
            ""
        }
    );
    if !info.cameras.is_empty() {
        let list: Vec<String> = info
            .cameras
            .iter()
            .map(|c| {
                format!(
                    "{} `{}` ({})",
                    c.node,
                    c.name,
                    camera_kind(&c.track.at(0.0))
                )
            })
            .collect();
        let _ = writeln!(
            s,
            "cameras     {} (--camera-node NAME|INDEX)",
            list.join(", ")
        );
    }
    for w in &info.warnings {
        let _ = writeln!(s, "warning     {w}");
    }
    s
}

/// `perspective, 40.0°` or `orthographic, half height H`.
fn camera_kind(cam: &dynray::Camera) -> String {
    match cam.ortho {
        Some(h) => format!("orthographic, half height {h}"),
        None => format!("perspective, {:.1}° vertical field of view", cam.vfov_deg),
    }
}

/// The materials line of `dynray info`, and what the materials use that is not modelled.
fn appearance_text(app: &dynray::Appearance) -> String {
    let mut s = String::new();
    if app.materials.is_empty() {
        return s;
    }
    let textured = app
        .materials
        .iter()
        .filter(|m| m.base_texture.is_some())
        .count();
    let _ = writeln!(
        s,
        "materials   {} ({textured} with a base colour texture), {} image{} decoded{}{}",
        app.materials.len(),
        app.images.len(),
        if app.images.len() == 1 { "" } else { "s" },
        if app.uv.is_empty() { "" } else { ", TEXCOORD" },
        if app.color.is_empty() {
            ""
        } else {
            ", COLOR_0"
        },
    );
    let single = app.materials.iter().filter(|m| !m.double_sided).count();
    let masked = app
        .materials
        .iter()
        .filter(|m| matches!(m.alpha, dynray::AlphaMode::Mask(_)))
        .count();
    if single + masked > 0 {
        let _ = writeln!(
            s,
            "culled      {single} single-sided (back faces not hit), {masked} alpha MASK \
             (texels below the cutoff not hit), in every structure but Embree's"
        );
    }
    for u in &app.unmodelled {
        let _ = writeln!(s, "unmodelled  {u}");
    }
    s
}

pub fn run(a: InfoArgs) -> Result<()> {
    let (scene, info) = match a.scene.scene.as_deref() {
        Some(name) if dynray::procedural::Procedural::from_name(name).is_none() => {
            let l = scene_arg::load_file_info(Path::new(name), &a.scene)?;
            (l.scene, l.info)
        }
        _ => (
            scene_arg::load(&a.scene)?,
            LoadInfo {
                format: "procedural".into(),
                ..LoadInfo::default()
            },
        ),
    };
    print!("{}", report(&scene, &info, a.samples, a.all_meshes));
    Ok(())
}
