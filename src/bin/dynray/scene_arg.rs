//! The SCENE argument: a built-in procedural scene name, or a scene file.

use anyhow::{bail, Context, Result};
use dynray::procedural::{default_scene, Procedural};
use dynray::{fit_camera, Fit, Scene};
use std::path::Path;

/// Frames the automatic camera is fitted to at most (evenly spaced over the range, first and last
/// included), so a long clip is framed in bounded time.
const MAX_FIT_FRAMES: usize = 512;

/// Options shared by every command that takes a scene.
#[derive(clap::Args, Debug, Clone)]
pub struct SceneArgs {
    /// A built-in scene (wave, marbles, twister, explode) or a scene file. Default: the built-in
    /// animation (twister, 16K triangles).
    pub scene: Option<String>,
    /// Triangle count of a built-in scene.
    #[arg(long, default_value_t = dynray::procedural::DEFAULT_TRIANGLES)]
    pub triangles: usize,
    /// Seed of a built-in scene.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Animation clip of a glTF scene, by name or index (default: the first).
    #[arg(long)]
    pub clip: Option<String>,
    /// Frame rate of a loaded scene (and of the files of an OBJ sequence). Default: 30.
    #[arg(long)]
    pub fps: Option<f32>,
    /// Automatic camera: `clip` (one camera that sees every frame of the range tightly) or
    /// `frame` (each frame fitted on its own). Default: `clip` for scene files without a camera;
    /// a camera in the file, and the built-in scenes' cameras, are kept unless `--fit` is given.
    #[arg(long, value_parser = parse_fit)]
    pub fit: Option<Fit>,
    /// A fixed camera: `eye=X,Y,Z,target=X,Y,Z[,up=X,Y,Z][,fov=DEG]` (up +Y and a 40° vertical
    /// field of view by default). Replaces the file's camera and the automatic fit.
    #[arg(long, value_parser = parse_camera, conflicts_with_all = ["fit", "camera_node"])]
    pub camera: Option<dynray::Camera>,
    /// A glTF camera node, by name or node index, animated with its node (`dynray info` lists
    /// them). Replaces the scene's first camera and the automatic fit.
    #[arg(long, conflicts_with = "fit")]
    pub camera_node: Option<String>,
}

fn parse_camera(s: &str) -> std::result::Result<dynray::Camera, String> {
    dynray::Camera::parse(s).map_err(|e| e.to_string())
}

fn parse_fit(s: &str) -> std::result::Result<Fit, String> {
    Fit::parse(s).map_err(|e| e.to_string())
}

/// A loaded scene and whether its camera was chosen on purpose (a file's camera, or a built-in
/// scene's) rather than by the loader's fallback framing.
pub struct LoadedScene {
    pub scene: Scene,
    pub own_camera: bool,
}

impl LoadedScene {
    /// Fits the automatic camera (see [`SceneArgs::fit`]) to the frame range `frames` (all of
    /// it, before any sharding, so every shard frames the same way) for a `width × height`
    /// image. Returns the fit used, if any.
    pub fn frame(
        mut self,
        fit: Option<Fit>,
        frames: std::ops::Range<u32>,
        width: u32,
        height: u32,
    ) -> (Scene, Option<Fit>) {
        let fit = fit.or((!self.own_camera).then_some(Fit::Clip));
        if let Some(mode) = fit {
            let picked = spread(frames, MAX_FIT_FRAMES);
            self.scene
                .set_camera(fit_camera(&self.scene, &picked, width, height, mode));
        }
        (self.scene, fit)
    }
}

/// At most `max` frames of `r`, evenly spaced, first and last included.
fn spread(r: std::ops::Range<u32>, max: usize) -> Vec<u32> {
    let n = r.len();
    if n <= max {
        return r.collect();
    }
    let last = (n - 1) as u64;
    (0..max as u64)
        .map(|i| r.start + (i * last / (max as u64 - 1)) as u32)
        .collect()
}

/// Loads the scene the arguments name, with its own camera.
pub fn load(a: &SceneArgs) -> Result<Scene> {
    Ok(load_scene(a)?.scene)
}

/// Loads the scene the arguments name and says whether its camera is its own, with the camera
/// of `--camera` or `--camera-node` when given.
pub fn load_scene(a: &SceneArgs) -> Result<LoadedScene> {
    let mut l = load_scene_own(a)?;
    if let Some(c) = a.camera {
        l.scene.set_camera(dynray::CameraTrack::Fixed(c));
        l.own_camera = true;
    }
    Ok(l)
}

/// The camera node `sel` (a node name, else a node index) of `info`.
fn pick_camera_node(info: &dynray::io::LoadInfo, sel: &str) -> Result<dynray::CameraTrack> {
    let found = info.cameras.iter().find(|c| c.name == sel).or_else(|| {
        let i: u32 = sel.parse().ok()?;
        info.cameras.iter().find(|c| c.node == i)
    });
    match found {
        Some(c) => Ok(c.track.clone()),
        None => {
            let list: Vec<String> = info
                .cameras
                .iter()
                .map(|c| format!("{} `{}`", c.node, c.name))
                .collect();
            bail!(
                "--camera-node {sel}: no camera node of that name or index; the scene has {}",
                if list.is_empty() {
                    "none".to_string()
                } else {
                    list.join(", ")
                }
            )
        }
    }
}

/// Loads the scene the arguments name with its own camera (or `--camera-node`'s).
fn load_scene_own(a: &SceneArgs) -> Result<LoadedScene> {
    let file = a
        .scene
        .as_deref()
        .filter(|n| Procedural::from_name(n).is_none());
    if let (Some(sel), None) = (a.camera_node.as_deref(), file) {
        bail!("--camera-node {sel}: only scene files have camera nodes");
    }
    let Some(name) = a.scene.as_deref() else {
        return Ok(LoadedScene {
            scene: default_scene()?,
            own_camera: true,
        });
    };
    if let Some(p) = Procedural::from_name(name) {
        let scene = p
            .build(a.triangles, a.seed)
            .with_context(|| format!("building scene `{name}`"))?;
        return Ok(LoadedScene {
            scene,
            own_camera: true,
        });
    }
    let path = Path::new(name);
    let pattern = path
        .file_name()
        .is_some_and(|n| n.to_string_lossy().contains(['#', '*', '?']));
    if !path.exists() && !pattern {
        bail!(
            "scene `{name}`: no such file, and not a built-in scene (wave, marbles, twister, explode)"
        );
    }
    let mut l = load_file_info(path, a)?;
    if let Some(sel) = a.camera_node.as_deref() {
        l.scene.set_camera(pick_camera_node(&l.info, sel)?);
    }
    Ok(LoadedScene {
        own_camera: l.info.file_camera,
        scene: l.scene,
    })
}

/// Loads a scene file with what the loader found (for `dynray info`).
pub fn load_file_info(path: &Path, a: &SceneArgs) -> Result<dynray::io::Loaded> {
    let opts = dynray::io::LoadOptions {
        clip: a.clip.clone(),
        fps: a.fps,
    };
    dynray::io::load(path, &opts).with_context(|| format!("loading scene `{}`", path.display()))
}

#[cfg(test)]
mod tests {
    use super::spread;

    #[test]
    fn spread_keeps_ends_and_bound() {
        assert_eq!(spread(3..7, 10), vec![3, 4, 5, 6]);
        let s = spread(0..1_000_000, 512);
        assert_eq!(s.len(), 512);
        assert_eq!((s[0], s[511]), (0, 999_999));
        assert!(s.windows(2).all(|w| w[0] < w[1]));
    }
}
