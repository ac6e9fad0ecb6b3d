//! Wavefront OBJ loader (with `tobj`): a single file as a static scene, or a numbered sequence
//! of files (a folder, a `frame_####.obj` pattern, or a `*`/`?` glob) as keyframes played at a
//! frame rate, linearly interpolated between files (`p(t) = pᵢ + (pᵢ₊₁ − pᵢ)·s`).
//! Polygons are fan-triangulated; points and lines are skipped. Every frame of a sequence must
//! have the connectivity of the first, else the error names the first frame that differs.
//! Materials (`mtllib`, read by [`read`], not by [`parse`]): each object's `usemtl` material gives
//! its diffuse colour `Kd` and dissolve `d` as the base colour (full mode) and the mesh colour
//! (eye mode); a material library is read only from inside the OBJ file's folder (relative path,
//! no `..`, symbolic links resolved and refused when they leave it). A missing or unreadable
//! library, and what a material uses that is not modelled (`map_Kd` and the other textures), are
//! warnings (`dynray info`), never errors: the objects keep their palette colours.

use crate::error::{Error, Result};
use crate::io::{LoadInfo, LoadOptions, Loaded};
use crate::math::Aabb;
use crate::scene::{
    Animation, Appearance, Camera, CameraTrack, Keyframes, Material, Mesh, MotionKind, Scene,
    StaticPositions,
};
use glam::Vec3A;
use rayon::prelude::*;
use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The geometry of one OBJ file.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjGeometry {
    /// Object / group names with their triangle ranges.
    pub models: Vec<(String, std::ops::Range<u32>)>,
    /// Vertex positions.
    pub positions: Vec<Vec3A>,
    /// Triangles as indices into `positions`.
    pub triangles: Vec<[u32; 3]>,
    /// Materials of the file's material libraries ([`read`] only; empty from [`parse`]).
    pub materials: Vec<Material>,
    /// The material of every model (`usemtl`), as an index into `materials`.
    pub model_material: Vec<Option<u32>>,
    /// What could not be read or is not modelled (material libraries, textures).
    pub warnings: Vec<String>,
}

const PALETTE: [[f32; 3]; 6] = [
    [0.80, 0.62, 0.45],
    [0.45, 0.62, 0.80],
    [0.55, 0.78, 0.50],
    [0.82, 0.50, 0.55],
    [0.75, 0.72, 0.45],
    [0.62, 0.52, 0.80],
];

/// Parses OBJ text; `path` names the file in errors. No other file is opened: `mtllib` is
/// ignored (see [`read`]).
pub fn parse(path: &Path, bytes: &[u8]) -> Result<ObjGeometry> {
    parse_with(path, bytes, false)
}

/// [`parse`], reading the material libraries from `path`'s folder when `materials` is set.
fn parse_with(path: &Path, bytes: &[u8], materials: bool) -> Result<ObjGeometry> {
    // `..Default::default()` keeps this compiling if another crate turns on tobj's optional
    // fields (`merging`, `reordering`).
    #[allow(clippy::needless_update)]
    let opts = tobj::LoadOptions {
        single_index: false,
        triangulate: true,
        ignore_points: true,
        ignore_lines: true,
        ..Default::default()
    };
    let bytes = fo_as_f(bytes);
    let mut reader = std::io::Cursor::new(&bytes[..]);
    let warnings = RefCell::new(Vec::new());
    let (models, mats) = tobj::load_obj_buf(&mut reader, &opts, |lib| {
        if !materials {
            return Err(tobj::LoadError::OpenFileFailed);
        }
        let parsed = read_mtl(path, lib).and_then(|bytes| {
            tobj::load_mtl_buf(&mut std::io::Cursor::new(bytes))
                .map_err(|e| format!("material library `{}` not read: {e}", lib.display()))
        });
        parsed.map_err(|why| {
            warnings.borrow_mut().push(why);
            tobj::LoadError::OpenFileFailed
        })
    })
    .map_err(|e| Error::invalid_file(path, format!("OBJ parse error: {e}")))?;
    let mut g = ObjGeometry {
        models: Vec::new(),
        positions: Vec::new(),
        triangles: Vec::new(),
        materials: Vec::new(),
        model_material: Vec::new(),
        warnings: warnings.into_inner(),
    };
    if materials {
        // tobj reports a failed library again here when no other library loaded: said above.
        let mats = mats.unwrap_or_default();
        g.materials = mats.iter().map(|m| material(m, &mut g.warnings)).collect();
    }
    for (mi, m) in models.iter().enumerate() {
        let mesh = &m.mesh;
        let first = g.positions.len();
        let nv = mesh.positions.len() / 3;
        for (i, c) in mesh.positions.chunks_exact(3).enumerate() {
            // tobj's `Float` is f64 under its `use_f64` feature.
            #[allow(clippy::unnecessary_cast)]
            let p = Vec3A::new(c[0] as f32, c[1] as f32, c[2] as f32);
            if !p.is_finite() {
                return Err(Error::invalid_file(
                    path,
                    format!("object {mi} `{}`: vertex {i} is not finite ({p})", m.name),
                ));
            }
            g.positions.push(p);
        }
        if mesh.indices.len() % 3 != 0 {
            return Err(Error::invalid_file(
                path,
                format!("object {mi} `{}`: faces did not triangulate", m.name),
            ));
        }
        let t0 = g.triangles.len() as u32;
        for c in mesh.indices.chunks_exact(3) {
            if let Some(&bad) = c.iter().find(|&&v| v as usize >= nv) {
                return Err(Error::invalid_file(
                    path,
                    format!(
                        "object {mi} `{}`: face index {bad} beyond its {nv} vertices",
                        m.name
                    ),
                ));
            }
            let f = first as u32;
            g.triangles.push([c[0] + f, c[1] + f, c[2] + f]);
        }
        g.models
            .push((m.name.clone(), t0..g.triangles.len() as u32));
        g.model_material.push(
            mesh.material_id
                .filter(|&i| i < g.materials.len())
                .map(|i| i as u32),
        );
    }
    if u32::try_from(g.positions.len()).is_err() {
        return Err(Error::invalid_file(path, "more than 2³² vertices"));
    }
    Ok(g)
}

/// The text with every `fo` statement (the obsolete synonym of `f` in the OBJ specification,
/// Appendix B1 "Obsolete statements", which tobj does not know and would skip) rewritten as `f`
/// in place (`fo` → `f `, same length); borrowed when there is none.
fn fo_as_f(bytes: &[u8]) -> std::borrow::Cow<'_, [u8]> {
    let is_fo = |line: &[u8]| {
        let l = line.trim_ascii_start();
        l.len() > 2 && l.starts_with(b"fo") && l[2].is_ascii_whitespace()
    };
    if !bytes.split(|&b| b == b'\n').any(is_fo) {
        return std::borrow::Cow::Borrowed(bytes);
    }
    let mut out = bytes.to_vec();
    let mut start = 0;
    for line in bytes.split(|&b| b == b'\n') {
        if is_fo(line) {
            let lead = line.len() - line.trim_ascii_start().len();
            out[start + lead + 1] = b' ';
        }
        start += line.len() + 1;
    }
    std::borrow::Cow::Owned(out)
}

/// Reads and parses one OBJ file with its material libraries (see the module docs).
pub fn read(path: &Path) -> Result<ObjGeometry> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse_with(path, &bytes, true)
}

/// The bytes of the material library `lib` named by `obj`, from `obj`'s folder only; the reason
/// as a warning when it cannot be read.
fn read_mtl(obj: &Path, lib: &Path) -> std::result::Result<Vec<u8>, String> {
    use std::path::Component;
    let shown = lib.display();
    if lib
        .components()
        .any(|c| !matches!(c, Component::Normal(_) | Component::CurDir))
    {
        return Err(format!(
            "material library `{shown}` not read: only files inside the OBJ's folder are"
        ));
    }
    let dir = obj.parent().unwrap_or(Path::new(""));
    crate::io::read_confined(obj, "material library", dir, lib, None)
        .map_err(|e| format!("material library `{shown}` not read: {e}"))
}

/// dynray's material for an OBJ material: `Kd` (default 0.8 grey, the MTL default) with
/// dissolve `d` as alpha; double-sided (OBJ has no culling flag); unmodelled maps are warned.
fn material(m: &tobj::Material, warnings: &mut Vec<String>) -> Material {
    #[allow(clippy::unnecessary_cast)]
    let kd = m.diffuse.map_or([0.8; 3], |c| c.map(|x| x as f32));
    #[allow(clippy::unnecessary_cast)]
    let d = m.dissolve.map_or(1.0, |x| x as f32);
    let fin = |x: f32| {
        if x.is_finite() {
            x.clamp(0.0, 1.0)
        } else {
            1.0
        }
    };
    for (what, t) in [
        ("map_Kd", &m.diffuse_texture),
        ("map_Ks", &m.specular_texture),
        ("map_Bump/norm", &m.normal_texture),
        ("map_d", &m.dissolve_texture),
    ] {
        if t.is_some() {
            warnings.push(format!(
                "material `{}`: {what} is not read (OBJ textures are not modelled)",
                m.name
            ));
        }
    }
    Material {
        name: m.name.clone(),
        base_color: [fin(kd[0]), fin(kd[1]), fin(kd[2]), fin(d)],
        ..Material::default()
    }
}

/// The scene's appearance from the first file's materials (`None` when it has none).
fn appearance(g: &ObjGeometry) -> Option<Appearance> {
    if g.materials.is_empty() {
        return None;
    }
    Some(Appearance {
        materials: g.materials.clone(),
        mesh_material: g.model_material.clone(),
        ..Appearance::default()
    })
}

fn meshes_of(g: &ObjGeometry) -> Vec<Mesh> {
    // Vertex ranges: objects own consecutive vertex blocks in file order.
    let mut meshes = Vec::with_capacity(g.models.len());
    let mut v0 = 0u32;
    for (i, (name, tris)) in g.models.iter().enumerate() {
        let v1 = g.triangles[tris.start as usize..tris.end as usize]
            .iter()
            .flatten()
            .map(|&v| v + 1)
            .max()
            .unwrap_or(v0)
            .max(v0);
        meshes.push(Mesh {
            name: if name.is_empty() {
                format!("object{i}")
            } else {
                name.clone()
            },
            color: g
                .model_material
                .get(i)
                .copied()
                .flatten()
                .and_then(|m| g.materials.get(m as usize))
                .map_or(PALETTE[i % PALETTE.len()], |m| {
                    [m.base_color[0], m.base_color[1], m.base_color[2]]
                }),
            tris: tris.clone(),
            verts: v0..v1,
        });
        v0 = v1;
    }
    if let Some(last) = meshes.last_mut() {
        last.verts.end = g.positions.len() as u32;
    }
    meshes
}

fn scene_name(path: &Path) -> String {
    let p = if super::load::is_pattern(path) {
        path.parent().unwrap_or(path)
    } else {
        path
    };
    p.file_stem()
        .map_or_else(|| "obj".into(), |s| s.to_string_lossy().into_owned())
}

fn framing(b: &Aabb) -> CameraTrack {
    CameraTrack::Fixed(Camera::framing(b, Vec3A::new(0.6, 0.4, 1.0), 40.0))
}

/// Loads one OBJ file as a static scene.
pub fn load_file(path: &Path, opts: &LoadOptions) -> Result<Loaded> {
    let g = read(path)?;
    let b = g
        .positions
        .iter()
        .fold(Aabb::EMPTY, |b, &p| b.union(Aabb::new(p, p)));
    let meshes = meshes_of(&g);
    let n = g.triangles.len();
    let look = appearance(&g);
    let anim: Arc<dyn Animation> = Arc::new(StaticPositions(g.positions));
    let mut scene = Scene::new(
        scene_name(path),
        meshes,
        g.triangles,
        anim,
        framing(&b),
        (0.0, 0.0),
        opts.fps.unwrap_or(crate::io::DEFAULT_FPS),
    )?;
    if let Some(a) = look {
        scene.set_appearance(a)?;
    }
    Ok(Loaded {
        scene,
        info: LoadInfo {
            format: "OBJ".into(),
            document_triangles: n,
            warnings: g.warnings,
            ..LoadInfo::default()
        },
    })
}

/// Matches a file name against a pattern: `#` runs match at least that many digits, `*` any
/// run, `?` one character.
fn matches(pat: &[char], name: &[char]) -> bool {
    match pat.first() {
        None => name.is_empty(),
        Some('*') => (0..=name.len()).any(|k| matches(&pat[1..], &name[k..])),
        Some('?') => !name.is_empty() && matches(&pat[1..], &name[1..]),
        Some('#') => {
            let run = pat.iter().take_while(|&&c| c == '#').count();
            let digits = name.iter().take_while(|c| c.is_ascii_digit()).count();
            (run..=digits).any(|k| matches(&pat[run..], &name[k..]))
        }
        Some(&c) => name.first() == Some(&c) && matches(&pat[1..], &name[1..]),
    }
}

/// The numeric value of the last run of digits in a file name (for ordering frames).
fn frame_number(name: &str) -> Option<u64> {
    let b = name.as_bytes();
    let end = b.iter().rposition(|c| c.is_ascii_digit())? + 1;
    let start = b[..end]
        .iter()
        .rposition(|c| !c.is_ascii_digit())
        .map_or(0, |i| i + 1);
    name[start..end].parse().ok()
}

/// The files of a sequence, in frame order.
pub fn sequence_files(path: &Path) -> Result<Vec<PathBuf>> {
    let (dir, pattern): (PathBuf, Vec<char>) = if path.is_dir() {
        (path.to_path_buf(), "*.obj".chars().collect())
    } else {
        let dir = path
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        if dir.to_string_lossy().contains(['*', '?', '#']) {
            return Err(Error::arg(
                "scene",
                format!(
                    "`{}`: patterns are only allowed in the file name",
                    path.display()
                ),
            ));
        }
        (dir.to_path_buf(), name.chars().collect())
    };
    let rd = std::fs::read_dir(&dir).map_err(|e| Error::io(&dir, e))?;
    let mut files = Vec::new();
    for entry in rd {
        let entry = entry.map_err(|e| Error::io(&dir, e))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        let lower: Vec<char> = name.to_ascii_lowercase().chars().collect();
        let pat: Vec<char> = pattern.iter().map(|c| c.to_ascii_lowercase()).collect();
        if matches(&pat, &lower) && entry.path().is_file() {
            files.push((frame_number(&name), name, entry.path()));
        }
    }
    if files.is_empty() {
        return Err(Error::invalid_file(
            path,
            "no OBJ frame files match this folder or pattern",
        ));
    }
    files.sort_by(|a, b| a.0.cmp(&b.0).then_with(|| a.1.cmp(&b.1)));
    Ok(files.into_iter().map(|f| f.2).collect())
}

/// Loads a numbered sequence of OBJ files as keyframes at `opts.fps` (files parsed in parallel
/// on the current rayon pool).
pub fn load_sequence(path: &Path, opts: &LoadOptions) -> Result<Loaded> {
    let files = sequence_files(path)?;
    let fps = opts.fps.unwrap_or(crate::io::DEFAULT_FPS);
    let frames: Vec<Result<ObjGeometry>> = files.par_iter().map(|f| read(f)).collect();
    let mut frames = frames.into_iter();
    let mut first = match frames.next() {
        Some(r) => r?,
        None => return Err(Error::invalid_file(path, "empty sequence")),
    };
    let mut keys = Vec::with_capacity(files.len());
    let mut bounds = Aabb::EMPTY;
    for (i, g) in frames.enumerate() {
        let i = i + 1;
        let g = g?;
        let differ = if g.positions.len() != first.positions.len() {
            Some(format!(
                "{} vertices, frame 0 has {}",
                g.positions.len(),
                first.positions.len()
            ))
        } else if g.triangles.len() != first.triangles.len() {
            Some(format!(
                "{} triangles, frame 0 has {}",
                g.triangles.len(),
                first.triangles.len()
            ))
        } else {
            g.triangles
                .iter()
                .zip(&first.triangles)
                .position(|(a, b)| a != b)
                .map(|t| {
                    format!(
                        "triangle {t} is {:?}, in frame 0 it is {:?}",
                        g.triangles[t], first.triangles[t]
                    )
                })
        };
        if let Some(why) = differ {
            return Err(Error::invalid_file(
                &files[i],
                format!(
                    "sequence frame {i}: connectivity differs from frame 0 ({}): {why}",
                    files[0].display()
                ),
            ));
        }
        bounds = g
            .positions
            .iter()
            .fold(bounds, |b, &p| b.union(Aabb::new(p, p)));
        keys.push(g.positions);
    }
    bounds = first
        .positions
        .iter()
        .fold(bounds, |b, &p| b.union(Aabb::new(p, p)));
    let meshes = meshes_of(&first);
    let n = first.triangles.len();
    let look = appearance(&first);
    let warnings = std::mem::take(&mut first.warnings);
    let nframes = keys.len() + 1;
    let mut all = Vec::with_capacity(nframes);
    all.push(first.positions);
    all.extend(keys);
    let times: Vec<f32> = (0..nframes).map(|k| k as f32 / fps).collect();
    let end = times.last().copied().unwrap_or(0.0);
    let motion = if nframes > 1 {
        MotionKind::Incoherent
    } else {
        MotionKind::Static
    };
    let anim: Arc<dyn Animation> = Arc::new(Keyframes::new(times, all, motion)?);
    let mut scene = Scene::new(
        scene_name(path),
        meshes,
        first.triangles,
        anim,
        framing(&bounds),
        (0.0, end),
        fps,
    )?;
    if let Some(a) = look {
        scene.set_appearance(a)?;
    }
    Ok(Loaded {
        scene,
        info: LoadInfo {
            format: "OBJ sequence".into(),
            document_triangles: n,
            frames: Some(nframes),
            warnings,
            ..LoadInfo::default()
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patterns_match_frame_names() {
        let m = |p: &str, n: &str| {
            matches(
                &p.chars().collect::<Vec<_>>(),
                &n.chars().collect::<Vec<_>>(),
            )
        };
        assert!(m("frame_####.obj", "frame_0001.obj"));
        assert!(m("frame_####.obj", "frame_12345.obj"));
        assert!(!m("frame_####.obj", "frame_001.obj"));
        assert!(!m("frame_####.obj", "frame_0001.objx"));
        assert!(m("*.obj", "0001.obj"));
        assert!(m("f?.obj", "f1.obj"));
        assert!(!m("*.obj", "a.mtl"));
        assert_eq!(frame_number("frame_0012.obj"), Some(12));
        assert_eq!(frame_number("x.obj"), None);
    }

    fn temp_dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("dynray-obj-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&d).expect("temp dir");
        d
    }

    const TWO_OBJECTS: &str = "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\n\
        o red\nusemtl red\nf 1 2 3\no plain\nusemtl nowhere\nf 2 4 3\n";

    /// `usemtl` gives an object its `Kd` and `d` (base colour and mesh colour); an unknown
    /// material name keeps the palette; `map_Kd` is warned about, not read.
    #[test]
    fn material_libraries_give_kd_and_warn_about_textures() {
        let d = temp_dir("mtl");
        std::fs::write(d.join("a.obj"), TWO_OBJECTS).unwrap();
        std::fs::write(
            d.join("m.mtl"),
            "newmtl red\nKd 0.9 0.1 0.2\nd 0.5\nmap_Kd red.png\n",
        )
        .unwrap();
        let loaded = load_file(&d.join("a.obj"), &LoadOptions::default()).expect("loads");
        let a = loaded.scene.appearance();
        assert_eq!(a.materials.len(), 1);
        assert_eq!(a.materials[0].base_color, [0.9, 0.1, 0.2, 0.5]);
        assert_eq!(a.mesh_material, vec![Some(0), None]);
        assert_eq!(loaded.scene.meshes()[0].color, [0.9, 0.1, 0.2]);
        assert_eq!(loaded.scene.meshes()[1].color, PALETTE[1]);
        assert!(
            loaded.info.warnings.iter().any(|w| w.contains("map_Kd")),
            "{:?}",
            loaded.info.warnings
        );
        // `parse` alone opens no file.
        let g = parse(&d.join("a.obj"), TWO_OBJECTS.as_bytes()).unwrap();
        assert!(g.materials.is_empty() && g.warnings.is_empty());
        std::fs::remove_dir_all(&d).ok();
    }

    /// A library outside the folder, or missing, is a warning and the scene still loads.
    #[test]
    fn material_libraries_outside_the_folder_are_refused() {
        let d = temp_dir("mtl-out");
        let inner = d.join("scene");
        std::fs::create_dir_all(&inner).unwrap();
        std::fs::write(d.join("m.mtl"), "newmtl red\nKd 1 0 0\n").unwrap();
        for (lib, why) in [
            ("../m.mtl", "only files inside"),
            ("/etc/passwd", "only files inside"),
            ("missing.mtl", "not read"),
        ] {
            let text = TWO_OBJECTS.replace("mtllib m.mtl", &format!("mtllib {lib}"));
            std::fs::write(inner.join("a.obj"), text).unwrap();
            let loaded = load_file(&inner.join("a.obj"), &LoadOptions::default()).expect(lib);
            assert!(loaded.scene.appearance().materials.is_empty(), "{lib}");
            assert!(
                loaded.info.warnings.iter().any(|w| w.contains(why)),
                "{lib}: {:?}",
                loaded.info.warnings
            );
        }
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink(d.join("m.mtl"), inner.join("link.mtl")).unwrap();
            let text = TWO_OBJECTS.replace("mtllib m.mtl", "mtllib link.mtl");
            std::fs::write(inner.join("a.obj"), text).unwrap();
            let loaded = load_file(&inner.join("a.obj"), &LoadOptions::default()).unwrap();
            assert!(loaded.scene.appearance().materials.is_empty());
            assert!(
                loaded.info.warnings.iter().any(|w| w.contains("outside")),
                "{:?}",
                loaded.info.warnings
            );
        }
        std::fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn obsolete_fo_faces_are_read_as_f() {
        let text =
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\no a\nf 1 2 3\no b\n  fo 2 4 3\nfoo 1 2 3\n";
        let g = parse(Path::new("fo.obj"), text).expect("parse");
        assert_eq!(g.triangles.len(), 2, "{:?}", g.triangles);
        let [a, b, c] = g.triangles[1];
        assert_eq!(
            [
                g.positions[a as usize],
                g.positions[b as usize],
                g.positions[c as usize]
            ],
            [
                Vec3A::new(1.0, 0.0, 0.0),
                Vec3A::new(1.0, 1.0, 0.0),
                Vec3A::new(0.0, 1.0, 0.0)
            ]
        );
        assert!(matches!(
            fo_as_f(b"f 1 2 3\n"),
            std::borrow::Cow::Borrowed(_)
        ));
    }
}
