//! OBJ materials (Wavefront MTL): each object's `usemtl` material gives its diffuse colour `Kd`
//! and dissolve `d` as the base colour (full mode) and the mesh colour (eye mode), and its
//! `map_Kd` image, sampled through the corners' `vt` coordinates, multiplies the base colour
//! (repeat wrap, bilinear filter: the MTL defaults). Material libraries and images are read only
//! from inside the OBJ file's folder (relative path, no `..`, symbolic links resolved and
//! refused when they leave it) through the glTF loader's confined reader, and images are decoded
//! by the same PNG/JPEG decoder with its size limits, once per scene. A library or image that
//! cannot be used, `map_Kd` options, and the maps that are not modelled are warnings (`dynray
//! info`), never errors: the object then keeps its `Kd` (or its palette colour).

use super::obj::ObjGeometry;
use crate::scene::{Appearance, Material, Texture, TextureRef};
use std::path::{Component, Path};

/// `p` when it names a path inside the OBJ's folder, or why it is refused.
fn inside(p: &Path) -> std::result::Result<&Path, String> {
    if p.components()
        .any(|c| !matches!(c, Component::Normal(_) | Component::CurDir))
    {
        return Err("only files inside the OBJ's folder are".into());
    }
    Ok(p)
}

/// The bytes of the material library `lib` named by `obj`, from `obj`'s folder only; the reason
/// as a warning when it cannot be read.
pub(super) fn read_mtl(obj: &Path, lib: &Path) -> std::result::Result<Vec<u8>, String> {
    let shown = lib.display();
    let why = |e: String| format!("material library `{shown}` not read: {e}");
    let rel = inside(lib).map_err(why)?;
    let dir = obj.parent().unwrap_or(Path::new(""));
    crate::io::read_confined(obj, "material library", dir, rel, None)
        .map_err(|e| why(e.to_string()))
}

/// dynray's material for an OBJ material: `Kd` (default 0.8 grey, the MTL default) with
/// dissolve `d` as alpha; double-sided (OBJ has no culling flag); unmodelled maps are warned
/// (`map_Kd` is read by [`appearance`]).
pub(super) fn material(m: &tobj::Material, warnings: &mut Vec<String>) -> Material {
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
        ("map_Ks", &m.specular_texture),
        ("map_Bump/norm", &m.normal_texture),
        ("map_d", &m.dissolve_texture),
    ] {
        if t.is_some() {
            warnings.push(format!(
                "material `{}`: {what} is not read (only map_Kd is modelled)",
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

/// The image file of a `map_Kd` statement: the last word when the statement has options
/// (`-o`, `-s`, ... are not modelled: a warning), else the whole text (names may hold spaces).
fn map_file<'a>(material: &str, text: &'a str, warnings: &mut Vec<String>) -> &'a str {
    if text.starts_with('-') {
        warnings.push(format!(
            "material `{material}`: map_Kd options in `{text}` are ignored"
        ));
        return text.split_whitespace().last().unwrap_or(text);
    }
    text
}

/// The decoded image of `rel` (inside `obj`'s folder), or why it cannot be used.
fn read_image(obj: &Path, rel: &str) -> std::result::Result<crate::scene::Image, String> {
    let p = inside(Path::new(rel))?;
    let dir = obj.parent().unwrap_or(Path::new(""));
    let what = format!("map_Kd `{rel}`");
    crate::io::read_confined(obj, &what, dir, p, None)
        .and_then(|b| crate::io::texture::decode(&b, &what))
        .map_err(|e| e.to_string())
}

/// The scene's appearance from the first file's materials, their `map_Kd` images and the
/// vertices' texture coordinates (`None` when it has no material).
pub(super) fn appearance(
    g: &ObjGeometry,
    obj: &Path,
    warnings: &mut Vec<String>,
) -> Option<Appearance> {
    if g.materials.is_empty() {
        return None;
    }
    let mut app = Appearance {
        materials: g.materials.clone(),
        mesh_material: g.model_material.clone(),
        uv: g.uv.clone(),
        ..Appearance::default()
    };
    let mut by_file: Vec<(String, Option<u32>)> = Vec::new();
    for (mi, text) in g.material_textures.iter().enumerate() {
        let Some(text) = text else { continue };
        let name = app.materials[mi].name.clone();
        let file = map_file(&name, text, warnings).to_string();
        let texture = match by_file.iter().find(|f| f.0 == file) {
            Some(f) => f.1,
            None => {
                let t = match read_image(obj, &file) {
                    Ok(img) => {
                        app.images.push(img);
                        app.textures.push(Texture {
                            image: Some(app.images.len() as u32 - 1),
                            ..Texture::default()
                        });
                        Some(app.textures.len() as u32 - 1)
                    }
                    Err(why) => {
                        warnings.push(format!(
                            "material `{name}`: map_Kd `{file}` not read: {why}; drawn with its Kd"
                        ));
                        None
                    }
                };
                by_file.push((file, t));
                t
            }
        };
        if let Some(texture) = texture {
            app.materials[mi].base_texture = Some(TextureRef {
                texture,
                tex_coord: 0,
            });
            if app.uv.is_empty() {
                warnings.push(format!(
                    "material `{name}`: map_Kd is sampled at (0, 0): the file has no vt"
                ));
            }
        }
    }
    Some(app)
}

/// Multiplies the eye mode's flat colour of every mesh whose material has a texture by the
/// texture's mean (as the glTF loader does).
pub(super) fn texture_means(app: &Appearance, meshes: &mut [crate::scene::Mesh]) {
    for (i, mesh) in meshes.iter_mut().enumerate() {
        let mean = app
            .material_of(i as u32)
            .and_then(|m| m.base_texture)
            .and_then(|r| app.textures.get(r.texture as usize)?.image)
            .and_then(|i| app.images.get(i as usize))
            .map(|img| img.mean_linear());
        if let Some(mean) = mean {
            mesh.color = [0, 1, 2].map(|k| mesh.color[k] * mean[k]);
        }
    }
}
