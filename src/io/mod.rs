//! Input and output: scene loaders (glTF, OBJ) and frame writers (OpenEXR, PNG previews).
//! Every writer is atomic: it writes a temporary file beside the target (created with
//! `O_EXCL` under a name no other host, container or process can pick), flushes it to disk,
//! renames it onto the target and flushes the folder, so an interrupted render never leaves a
//! corrupt frame under the target's name.

#[cfg(feature = "exr")]
pub mod exr;

use crate::error::{Error, Result};
use std::hash::{BuildHasher, Hasher};
use std::path::{Path, PathBuf};

/// The prefix of every temporary name of `path`: `.NAME.tmp-`.
fn temp_prefix(path: &Path) -> String {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "frame".into());
    format!(".{name}.tmp-")
}

/// This machine's host name (`/proc/sys/kernel/hostname`, then `$HOSTNAME`), reduced to
/// `[A-Za-z0-9.]` so it can sit in a file name; `host` when neither is readable.
pub(crate) fn host_name() -> String {
    let raw = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_default();
    let clean: String = raw
        .trim()
        .chars()
        .filter(|c| c.is_ascii_alphanumeric() || *c == '.')
        .take(64)
        .collect();
    if clean.is_empty() {
        "host".into()
    } else {
        clean
    }
}

/// 64 random bits from the standard library's randomly seeded hasher (no extra dependency).
fn random_u64() -> u64 {
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u128(
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos()),
    );
    h.finish()
}

/// Reads exactly `len` bytes (the whole file for `None`) of the file `rel` inside `dir` (errors
/// name `scene_file`, the file that refers to it): symlinks are resolved and refused
/// when they leave the folder, only regular files are opened (no FIFO, device or folder), and
/// the size is checked before reading, so `/dev/zero` or a 2 GB sparse file costs nothing and
/// no byte of a refused file reaches an error message.
#[cfg(any(feature = "gltf", feature = "obj"))]
pub(crate) fn read_confined(
    scene_file: &Path,
    what: &str,
    dir: &Path,
    rel: &Path,
    len: Option<usize>,
) -> Result<Vec<u8>> {
    use std::io::Read;
    let full = dir.join(rel);
    let cant = |why: String| {
        Error::invalid_file(
            scene_file,
            format!("{what}: cannot read `{}`: {why}", rel.display()),
        )
    };
    let base = std::fs::canonicalize(if dir.as_os_str().is_empty() {
        Path::new(".")
    } else {
        dir
    })
    .map_err(|e| cant(format!("the scene folder: {e}")))?;
    let real = std::fs::canonicalize(&full).map_err(|e| cant(e.to_string()))?;
    if !real.starts_with(&base) {
        return Err(Error::invalid_file(
            scene_file,
            format!(
                "{what} URI `{}` refused: it resolves (through a symbolic link) outside the scene \
             folder",
                rel.display()
            ),
        ));
    }
    let meta = std::fs::metadata(&real).map_err(|e| cant(e.to_string()))?;
    if !meta.is_file() {
        return Err(cant("not a regular file".into()));
    }
    let len = match len {
        Some(l) => l,
        None => usize::try_from(meta.len()).map_err(|_| cant("too large".into()))?,
    };
    if meta.len() < len as u64 {
        return Err(Error::invalid_file(
            scene_file,
            format!(
                "{what} is truncated: {} bytes, byteLength says {len}",
                meta.len()
            ),
        ));
    }
    crate::budget::check(|| format!("{what} of {}", scene_file.display()), len as u64)?;
    let mut data = vec![0u8; len];
    std::fs::File::open(&real)
        .and_then(|mut f| f.read_exact(&mut data))
        .map_err(|e| cant(e.to_string()))?;
    Ok(data)
}

/// A temporary name for writing `path`: `.NAME.tmp-HOST-PID-RANDOM` in the same folder. Two
/// containers that share a folder (and a PID) still differ in the random suffix, and the file
/// is created with `O_EXCL`, so a collision is an error, never a shared file.
pub fn temp_path(path: &Path) -> PathBuf {
    path.with_file_name(format!(
        "{}{}-{}-{:016x}",
        temp_prefix(path),
        host_name(),
        std::process::id(),
        random_u64()
    ))
}

/// Flushes a folder's entry list to disk (after a rename into it).
fn sync_dir(dir: &Path) -> Result<()> {
    #[cfg(unix)]
    {
        let d = if dir.as_os_str().is_empty() {
            Path::new(".")
        } else {
            dir
        };
        std::fs::File::open(d)
            .and_then(|f| f.sync_all())
            .map_err(|e| Error::io(d, e))?;
    }
    let _ = dir;
    Ok(())
}

/// Writes a file atomically: a temporary name is reserved with `O_EXCL` ([`temp_path`]),
/// `write` fills it, then it is flushed (`fsync`), renamed onto `path`, and the folder is
/// flushed. On any error the temporary file is removed and `path` is untouched.
pub fn write_atomic(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let dir = path.parent().unwrap_or(Path::new(""));
    if !dir.as_os_str().is_empty() {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    let mut tmp = temp_path(path);
    let mut tries = 0;
    loop {
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
        {
            Ok(_) => break,
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && tries < 8 => {
                tries += 1;
                tmp = temp_path(path);
            }
            Err(e) => return Err(Error::io(&tmp, e)),
        }
    }
    let r = write(&tmp)
        .and_then(|()| {
            std::fs::OpenOptions::new()
                .write(true)
                .open(&tmp)
                .and_then(|f| f.sync_all())
                .map_err(|e| Error::io(&tmp, e))
        })
        .and_then(|()| std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e)))
        .and_then(|()| sync_dir(dir));
    if r.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    r
}

/// Writes `bytes` to `path` atomically (see [`write_atomic`]).
pub fn write_bytes_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic(path, |tmp| {
        std::fs::write(tmp, bytes).map_err(|e| Error::io(tmp, e))
    })
}

/// Whether process `pid` runs on this machine (Linux: `/proc/PID` exists). Elsewhere every
/// process counts as alive, so nothing is removed by mistake.
fn pid_alive(pid: u32) -> bool {
    if cfg!(target_os = "linux") && Path::new("/proc/self").exists() {
        Path::new(&format!("/proc/{pid}")).exists()
    } else {
        true
    }
}

/// Age after which a temporary file of another host is taken as left by a dead run.
const FOREIGN_TEMP_AGE: std::time::Duration = std::time::Duration::from_secs(6 * 3600);

/// Removes temporary files of `targets` ([`temp_path`] names) that runs which died left
/// behind: those of this host whose process is gone, and those of other hosts untouched for
/// six hours. Returns how many were removed. Unreadable folders are skipped.
pub fn clean_stale_temps(targets: &[PathBuf]) -> usize {
    use std::collections::{BTreeMap, BTreeSet};
    let mut by_dir: BTreeMap<PathBuf, BTreeSet<String>> = BTreeMap::new();
    for t in targets {
        let dir = t.parent().unwrap_or(Path::new("")).to_path_buf();
        by_dir.entry(dir).or_default().insert(temp_prefix(t));
    }
    let host = host_name();
    let mut removed = 0;
    for (dir, prefixes) in by_dir {
        let d = if dir.as_os_str().is_empty() {
            Path::new(".")
        } else {
            &dir
        };
        let Ok(entries) = std::fs::read_dir(d) else {
            continue;
        };
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let Some(rest) = prefixes.iter().find_map(|p| name.strip_prefix(p.as_str())) else {
                continue;
            };
            // HOST-PID-RANDOM; the host has no `-`.
            let mut parts = rest.splitn(3, '-');
            let (Some(h), Some(pid), Some(_)) = (parts.next(), parts.next(), parts.next()) else {
                continue;
            };
            let Ok(pid) = pid.parse::<u32>() else {
                continue;
            };
            let stale = if h == host {
                pid != std::process::id() && !pid_alive(pid)
            } else {
                e.metadata()
                    .and_then(|m| m.modified())
                    .ok()
                    .and_then(|m| m.elapsed().ok())
                    .is_some_and(|age| age > FOREIGN_TEMP_AGE)
            };
            if stale && std::fs::remove_file(e.path()).is_ok() {
                removed += 1;
            }
        }
    }
    removed
}

#[cfg(feature = "gltf")]
pub mod gltf;
mod load;
#[cfg(feature = "obj")]
pub mod obj;
#[cfg(feature = "obj")]
mod obj_attributes;
#[cfg(feature = "obj")]
mod obj_materials;
#[cfg(feature = "textures")]
// Used by the loaders; the feature alone builds it for its unit tests.
#[cfg_attr(not(any(feature = "gltf", feature = "obj")), allow(dead_code))]
pub(crate) mod texture;

pub use load::{
    load, load_scene, CameraNode, ClipInfo, LoadInfo, LoadOptions, Loaded, DEFAULT_FPS,
};
