//! Wavefront OBJ loader (with `tobj`): a single file as a static scene, or a numbered sequence
//! of files (a folder, a `frame_####.obj` pattern, or a `*`/`?` glob) as keyframes played at a
//! frame rate, linearly interpolated between files (`p(t) = pᵢ + (pᵢ₊₁ − pᵢ)·s`).
//! Polygons are fan-triangulated; points and lines are skipped. Every frame of a sequence must
//! have the connectivity of the first, else the error names the first frame that differs.
//! Face corners' texture coordinates (`vt`) and normals (`vn`) become per-vertex attributes by
//! splitting the vertices whose corners disagree (`obj_attributes`); the normals of a sequence
//! are interpolated between its files like the positions. Materials (`mtllib`, read by [`read`],
//! not by [`parse`]; `Kd`, `d`, `map_Kd`) are read from inside the OBJ file's folder only
//! (`obj_materials`).

use super::obj_attributes::{split, ObjAnimation};
use super::obj_materials::{appearance, material, read_mtl, texture_means};
use crate::error::{Error, Result};
use crate::io::{LoadInfo, LoadOptions, Loaded};
use crate::math::Aabb;
use crate::scene::{
    Animation, Camera, CameraTrack, Keyframes, Material, Mesh, MotionKind, Scene, StaticPositions,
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
    /// The `map_Kd` file name of every material (relative to the OBJ's folder), if any.
    pub material_textures: Vec<Option<String>>,
    /// Texture coordinates of every vertex (`vt`, with `v` flipped to point down like glTF's;
    /// zeros where a corner has none); empty when the file has none.
    pub uv: Vec<[f32; 2]>,
    /// Unit normals of every vertex (`vn`; zero where a model has none); empty when no model
    /// has usable normals.
    pub normals: Vec<Vec3A>,
    /// Which models have usable normals.
    pub model_normals: Vec<bool>,
    /// The vertex every vertex was split from (see `obj_attributes`); empty when none was.
    pub weld: Vec<u32>,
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
        material_textures: Vec::new(),
        uv: Vec::new(),
        normals: Vec::new(),
        model_normals: Vec::new(),
        weld: Vec::new(),
        warnings: warnings.into_inner(),
    };
    if materials {
        // tobj reports a failed library again here when no other library loaded: said above.
        let mats = mats.unwrap_or_default();
        g.materials = mats.iter().map(|m| material(m, &mut g.warnings)).collect();
        g.material_textures = mats.iter().map(|m| m.diffuse_texture.clone()).collect();
    }
    for (mi, m) in models.iter().enumerate() {
        add_model(path, mi, m, &mut g)?;
    }
    if g.uv.iter().all(|t| *t == [0.0; 2]) {
        g.uv = Vec::new();
    }
    if !g.model_normals.contains(&true) {
        g.normals = Vec::new();
    }
    if g.weld.iter().enumerate().all(|(i, &w)| i as u32 == w) {
        g.weld = Vec::new();
    }
    if u32::try_from(g.positions.len()).is_err() {
        return Err(Error::invalid_file(path, "more than 2³² vertices"));
    }
    Ok(g)
}

/// Appends model `mi` to `g`: its positions (split where its corners' `vt`/`vn` differ, see
/// `obj_attributes`), triangles, texture coordinates, normals and material.
fn add_model(path: &Path, mi: usize, m: &tobj::Model, g: &mut ObjGeometry) -> Result<()> {
    let mesh = &m.mesh;
    let bad = |msg: String| Error::invalid_file(path, format!("object {mi} `{}`: {msg}", m.name));
    let first = g.positions.len();
    let nv = mesh.positions.len() / 3;
    if !mesh.indices.len().is_multiple_of(3) {
        return Err(bad("faces did not triangulate".into()));
    }
    if let Some(&v) = mesh.indices.iter().find(|&&v| v as usize >= nv) {
        return Err(bad(format!("face index {v} beyond its {nv} vertices")));
    }
    let c = split(
        nv,
        &mesh.indices,
        &mesh.texcoord_indices,
        &mesh.normal_indices,
    );
    let has_vn = !mesh.normal_indices.is_empty() && mesh.normal_indices.len() == mesh.indices.len();
    let finite = mesh.normals.iter().all(|x| x.is_finite());
    if has_vn && !finite {
        g.warnings.push(format!(
            "object {mi} `{}`: a normal is not finite; its normals are computed from the \
             triangles instead",
            m.name
        ));
    }
    let usable = has_vn && finite;
    for (i, &p) in c.src.iter().enumerate() {
        // tobj's `Float` is f64 under its `use_f64` feature.
        #[allow(clippy::unnecessary_cast)]
        let v3 = |a: &[_], k: u32| {
            at(a, k, 3).map(|c| Vec3A::new(c[0] as f32, c[1] as f32, c[2] as f32))
        };
        match v3(&mesh.positions, p) {
            Some(v) if v.is_finite() => g.positions.push(v),
            v => return Err(bad(format!("vertex {p} is not finite ({v:?})"))),
        }
        g.weld.push((first + p as usize) as u32);
        #[allow(clippy::unnecessary_cast)]
        let uv = at(&mesh.texcoords, c.vt[i], 2)
            .map(|t| [t[0] as f32, 1.0 - t[1] as f32])
            .filter(|t| t.iter().all(|x| x.is_finite()));
        g.uv.push(uv.unwrap_or([0.0; 2]));
        let n = v3(&mesh.normals, c.vn[i]).filter(|_| usable);
        g.normals
            .push(n.map_or(Vec3A::ZERO, Vec3A::normalize_or_zero));
    }
    g.model_normals.push(usable);
    let t0 = g.triangles.len() as u32;
    let f = first as u32;
    g.triangles.extend(
        c.indices
            .chunks_exact(3)
            .map(|t| [t[0] + f, t[1] + f, t[2] + f]),
    );
    g.models
        .push((m.name.clone(), t0..g.triangles.len() as u32));
    g.model_material.push(
        mesh.material_id
            .filter(|&i| i < g.materials.len())
            .map(|i| i as u32),
    );
    Ok(())
}

/// The `k` values of entry `i` of a flat attribute array (`None` out of range, as for the
/// split's `NONE`).
fn at<T>(a: &[T], i: u32, k: usize) -> Option<&[T]> {
    let s = (i as usize).checked_mul(k)?;
    a.get(s..s.checked_add(k)?)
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

/// `positions` with the file normals `keys` (every key's normals at its time; the first
/// decides which models have them through `flags`) and the `weld` of split vertices, when there
/// are any.
fn with_normals(
    positions: Arc<dyn Animation>,
    (times, keys): (Vec<f32>, Vec<Vec<Vec3A>>),
    flags: Vec<bool>,
    weld: Vec<u32>,
    meshes: &[Mesh],
) -> Result<Arc<dyn Animation>> {
    let any = flags.contains(&true) && keys.first().is_some_and(|k| !k.is_empty());
    if !any && weld.is_empty() {
        return Ok(positions);
    }
    let normals = if any {
        Some(Keyframes::new(times, keys, MotionKind::Incoherent)?)
    } else {
        None
    };
    Ok(Arc::new(ObjAnimation {
        positions,
        normals,
        normal_meshes: flags,
        mesh_verts: meshes.iter().map(|m| m.verts.clone()).collect(),
        weld,
    }))
}

/// Loads one OBJ file as a static scene.
pub fn load_file(path: &Path, opts: &LoadOptions) -> Result<Loaded> {
    let mut g = read(path)?;
    let b = g
        .positions
        .iter()
        .fold(Aabb::EMPTY, |b, &p| b.union(Aabb::new(p, p)));
    let mut meshes = meshes_of(&g);
    let n = g.triangles.len();
    let mut warnings = std::mem::take(&mut g.warnings);
    let look = appearance(&g, path, &mut warnings);
    if let Some(a) = &look {
        texture_means(a, &mut meshes);
    }
    let normals = vec![std::mem::take(&mut g.normals)];
    let (weld, flags) = (std::mem::take(&mut g.weld), g.model_normals.clone());
    let anim = with_normals(
        Arc::new(StaticPositions(g.positions)),
        (vec![0.0], normals),
        flags,
        weld,
        &meshes,
    )?;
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
            warnings,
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
    let mut normal_keys = Vec::with_capacity(files.len());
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
        if g.model_normals == first.model_normals {
            normal_keys.push(g.normals);
        } else if first.model_normals.contains(&true) {
            first.warnings.push(format!(
                "sequence frame {i} ({}): its objects with vn differ from frame 0's; the normals \
                 are computed from the triangles instead",
                files[i].display()
            ));
            first.model_normals.fill(false);
        }
    }
    bounds = first
        .positions
        .iter()
        .fold(bounds, |b, &p| b.union(Aabb::new(p, p)));
    let mut meshes = meshes_of(&first);
    let n = first.triangles.len();
    let mut warnings = std::mem::take(&mut first.warnings);
    let look = appearance(&first, &files[0], &mut warnings);
    if let Some(a) = &look {
        texture_means(a, &mut meshes);
    }
    let nframes = keys.len() + 1;
    let mut all = Vec::with_capacity(nframes);
    all.push(first.positions);
    all.extend(keys);
    normal_keys.insert(0, first.normals);
    let times: Vec<f32> = (0..nframes).map(|k| k as f32 / fps).collect();
    let end = times.last().copied().unwrap_or(0.0);
    let motion = if nframes > 1 {
        MotionKind::Incoherent
    } else {
        MotionKind::Static
    };
    let positions = Arc::new(Keyframes::new(times.clone(), all, motion)?);
    let anim = with_normals(
        positions,
        (times, normal_keys),
        first.model_normals,
        first.weld,
        &meshes,
    )?;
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
    /// material name keeps the palette; a missing `map_Kd` image is warned about.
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
