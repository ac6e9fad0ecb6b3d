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
    if !path.exists() {
        bail!(
            "scene `{name}`: no such file, and not a built-in scene (wave, marbles, twister, explode)"
        );
    }
    load_file(path)
}

fn load_file(path: &Path) -> Result<Scene> {
    bail!(
        "scene `{}`: no loader for this file type in this build",
        path.display()
    )
}
