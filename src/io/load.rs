//! Scene files: one entry point, [`load_scene`], that dispatches on the path (a `.gltf`/`.glb`
//! file, an `.obj` file, a folder of `.obj` frames, or a numbered pattern / glob of them).

use crate::error::{Error, Result};
use crate::scene::Scene;
use std::path::Path;

/// Frame rate used when [`LoadOptions::fps`] is not given.
pub const DEFAULT_FPS: f32 = 30.0;

/// How to load a scene file.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LoadOptions {
    /// glTF animation clip, by name or by index (default: the first clip).
    pub clip: Option<String>,
    /// Frames per second: the scene's frame rate, and for an OBJ sequence the rate at which its
    /// files follow each other (default [`DEFAULT_FPS`]).
    pub fps: Option<f32>,
}

/// One animation clip of a file.
#[derive(Clone, Debug, PartialEq)]
pub struct ClipInfo {
    /// The clip's name in the file.
    pub name: String,
    /// The longest sampler input of the clip, in seconds.
    pub duration: f32,
    /// Channels that animate something drawn or a joint.
    pub channels: usize,
}

/// What a loader found besides the scene (for `dynray info`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LoadInfo {
    /// File format description.
    pub format: String,
    /// Triangles over all triangle primitives of the file's meshes (instancing not counted).
    pub document_triangles: usize,
    /// Largest joint count of a skin.
    pub joints: usize,
    /// Skins.
    pub skins: usize,
    /// Largest morph target count of a primitive.
    pub morph_targets: usize,
    /// Every clip of the file.
    pub clips: Vec<ClipInfo>,
    /// The clip the scene plays.
    pub clip: Option<usize>,
    /// Number of files of an OBJ sequence.
    pub frames: Option<usize>,
    /// Things skipped (non-triangle primitives, ...).
    pub warnings: Vec<String>,
    /// True when the scene's camera comes from the file (a glTF camera node); false when the
    /// loader framed the scene itself.
    pub file_camera: bool,
    /// The file's camera nodes (glTF), each animated with its node; the scene's camera is the
    /// first.
    pub cameras: Vec<CameraNode>,
}

/// A camera node of a file (what `--camera-node` picks).
#[derive(Clone, Debug, PartialEq)]
pub struct CameraNode {
    /// The node's index in the file.
    pub node: u32,
    /// The node's name (may be empty).
    pub name: String,
    /// The camera over time.
    pub track: crate::scene::CameraTrack,
}

/// A loaded scene and what the loader found.
#[derive(Clone, Debug)]
pub struct Loaded {
    /// The scene.
    pub scene: Scene,
    /// What the file held.
    pub info: LoadInfo,
}

/// True when the file name of `path` holds a `#` run or a glob character.
pub(crate) fn is_pattern(path: &Path) -> bool {
    path.file_name()
        .is_some_and(|n| n.to_string_lossy().contains(['#', '*', '?']))
}

/// Loads a scene file and reports what it holds: `.gltf`/`.glb`; `.obj` (static); a folder
/// of `.obj` files, a pattern like `frames/frame_####.obj` or a glob like `frames/*.obj`
/// (an OBJ keyframe sequence).
pub fn load(path: &Path, opts: &LoadOptions) -> Result<Loaded> {
    if let Some(fps) = opts.fps {
        if !(fps.is_finite() && fps > 0.0) {
            return Err(Error::arg(
                "fps",
                format!("{fps} is not a positive frame rate"),
            ));
        }
    }
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    #[cfg_attr(not(feature = "obj"), allow(unused_variables))]
    let sequence = path.is_dir() || is_pattern(path);
    match ext.as_str() {
        #[cfg(feature = "gltf")]
        "gltf" | "glb" if !sequence => crate::io::gltf::load(path, opts),
        #[cfg(feature = "obj")]
        "obj" if !sequence => crate::io::obj::load_file(path, opts),
        #[cfg(feature = "obj")]
        _ if sequence => crate::io::obj::load_sequence(path, opts),
        _ => {
            if !path.exists() {
                return Err(Error::io(
                    path,
                    std::io::Error::new(std::io::ErrorKind::NotFound, "no such file or folder"),
                ));
            }
            let supported: &[&str] = &[
                #[cfg(feature = "gltf")]
                ".gltf, .glb",
                #[cfg(feature = "obj")]
                ".obj, folders or patterns of .obj frames",
            ];
            Err(Error::Unsupported(format!(
                "{}: no loader for this file type in this build (supported: {})",
                path.display(),
                if supported.is_empty() {
                    "none: enable the `gltf` or `obj` feature".to_string()
                } else {
                    supported.join(", ")
                }
            )))
        }
    }
}

/// Loads a scene file (see [`load`]).
pub fn load_scene(path: impl AsRef<Path>, opts: &LoadOptions) -> Result<Scene> {
    load(path.as_ref(), opts).map(|l| l.scene)
}
