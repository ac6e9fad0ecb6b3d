//! Input and output: scene loaders (glTF, OBJ) and frame writers (OpenEXR, PNG previews).
//! Every writer is atomic: it writes a temporary file beside the target and renames it when
//! complete, so an interrupted render never leaves a corrupt frame.

#[cfg(feature = "exr")]
pub mod exr;

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// The temporary name used while `path` is being written: `.NAME.tmp-PID` in the same folder.
pub fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "frame".into());
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

/// Writes a file atomically: `write` fills the temporary path, which is then renamed onto
/// `path`. On any error the temporary file is removed and `path` is untouched.
pub fn write_atomic(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    let tmp = temp_path(path);
    let r = write(&tmp).and_then(|()| std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e)));
    if r.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    r
}

#[cfg(feature = "gltf")]
pub mod gltf;
mod load;
#[cfg(feature = "obj")]
pub mod obj;

pub use load::{load, load_scene, ClipInfo, LoadInfo, LoadOptions, Loaded, DEFAULT_FPS};
