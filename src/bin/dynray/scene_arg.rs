//! The SCENE argument: a built-in procedural scene name, or a scene file.

use anyhow::{bail, Context, Result};
use dynray::scene::procedural::{default_scene, Procedural};
use dynray::scene::Scene;
use std::path::Path;

/// Options shared by every command that takes a scene.
#[derive(clap::Args, Debug, Clone)]
pub struct SceneArgs {
    /// A built-in scene (wave, marbles, twister, explode) or a scene file. Default: the built-in
    /// animation (twister, 16K triangles).
    pub scene: Option<String>,
    /// Triangle count of a built-in scene.
    #[arg(long, default_value_t = dynray::scene::procedural::DEFAULT_TRIANGLES)]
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
}

/// Loads the scene the arguments name.
pub fn load(a: &SceneArgs) -> Result<Scene> {
    let Some(name) = a.scene.as_deref() else {
        return Ok(default_scene()?);
    };
    if let Some(p) = Procedural::from_name(name) {
        return p
            .build(a.triangles, a.seed)
            .with_context(|| format!("building scene `{name}`"));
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
    load_file(path, a)
}

/// Loads a scene file (glTF, GLB, OBJ, or an OBJ sequence: folder, `####` pattern or glob).
pub fn load_file(path: &Path, a: &SceneArgs) -> Result<Scene> {
    Ok(load_file_info(path, a)?.scene)
}

/// Loads a scene file with what the loader found (for `dynray info`).
pub fn load_file_info(path: &Path, a: &SceneArgs) -> Result<dynray::io::Loaded> {
    let opts = dynray::io::LoadOptions {
        clip: a.clip.clone(),
        fps: a.fps,
    };
    dynray::io::load(path, &opts).with_context(|| format!("loading scene `{}`", path.display()))
}
