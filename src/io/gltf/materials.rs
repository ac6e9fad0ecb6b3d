//! The material stage of the glTF loader (glTF 2.0 §3.9 materials, §3.8 textures, images and
//! samplers): base colour factor and texture (with its `texCoord` set and its sampler's wrap
//! and filter modes), emissive factor times `KHR_materials_emissive_strength`, `doubleSided`,
//! `alphaMode` and `alphaCutoff`; per primitive, its `TEXCOORD_n` and `COLOR_0`.
//!
//! Images are decoded once per scene, and only those a base colour texture uses; an image that
//! cannot be used (missing file, undecodable, larger than the texture limit or the memory
//! budget) becomes a warning and its textures sample as white, so the material's factors alone
//! colour the surface. What a material uses that the renderer does not model is listed in
//! [`Appearance::unmodelled`].

use super::data::{base64_decode, read_f32, safe_relative_uri, Ctx};
use crate::error::Result;
use crate::scene::{AlphaMode, Appearance, Filter, Material, Texture, TextureRef, Wrap};
use gltf::accessor::Dimensions;
use std::path::Path;

/// Reads every material, texture and used image of the document.
pub(super) fn read_appearance(
    ctx: &Ctx,
    doc: &gltf::Document,
    buffers: &[Vec<u8>],
    warnings: &mut Vec<String>,
) -> Appearance {
    let mut app = Appearance::default();
    let nimg = doc.images().len();
    let json = doc.as_json();
    let mut used = vec![false; nimg];
    for m in doc.materials() {
        let pbr = m.pbr_metallic_roughness();
        let base_texture = pbr.base_color_texture().map(|info| TextureRef {
            texture: info.texture().index() as u32,
            tex_coord: info.tex_coord(),
        });
        if let Some(r) = base_texture {
            if let Some(s) = texture_source(json, r.texture as usize, nimg) {
                used[s] = true;
            }
        }
        let fin = |x: f32, d: f32| if x.is_finite() { x } else { d };
        let strength = fin(m.emissive_strength().unwrap_or(1.0), 1.0).max(0.0);
        let alpha = match m.alpha_mode() {
            gltf::material::AlphaMode::Opaque => AlphaMode::Opaque,
            gltf::material::AlphaMode::Mask => {
                AlphaMode::Mask(fin(m.alpha_cutoff().unwrap_or(0.5), 0.5))
            }
            gltf::material::AlphaMode::Blend => AlphaMode::Blend,
        };
        app.materials.push(Material {
            name: m.name().unwrap_or("").to_string(),
            base_color: pbr.base_color_factor().map(|c| fin(c, 1.0).clamp(0.0, 1.0)),
            base_texture,
            emissive: m.emissive_factor().map(|c| fin(c, 0.0).max(0.0) * strength),
            double_sided: m.double_sided(),
            alpha,
        });
    }
    let mut image_slot = vec![None; nimg];
    for img in doc.images() {
        if !used[img.index()] {
            continue;
        }
        let what = format!("image {}", img.index());
        match image_bytes(ctx, buffers, &img, &what)
            .and_then(|b| crate::io::texture::decode(&b, &what))
        {
            Ok(decoded) => {
                image_slot[img.index()] = Some(app.images.len() as u32);
                app.images.push(decoded);
            }
            Err(e) => warnings.push(format!(
                "{e}; its textures are drawn as white (the material's factors only)"
            )),
        }
    }
    for t in doc.textures() {
        let s = t.sampler();
        let wrap = |w: gltf::texture::WrappingMode| match w {
            gltf::texture::WrappingMode::Repeat => Wrap::Repeat,
            gltf::texture::WrappingMode::ClampToEdge => Wrap::Clamp,
            gltf::texture::WrappingMode::MirroredRepeat => Wrap::Mirror,
        };
        app.textures.push(Texture {
            image: texture_source(json, t.index(), nimg).and_then(|i| image_slot[i]),
            wrap_s: wrap(s.wrap_s()),
            wrap_t: wrap(s.wrap_t()),
            filter: match s.mag_filter() {
                Some(gltf::texture::MagFilter::Nearest) => Filter::Nearest,
                _ => Filter::Bilinear,
            },
        });
    }
    app.unmodelled = unmodelled(doc);
    app
}

/// The image index of texture `t`, when it names one in range (a texture may have no source).
fn texture_source(json: &gltf::json::Root, t: usize, nimg: usize) -> Option<usize> {
    let s = json.textures.get(t)?.source.value();
    (s < nimg).then_some(s)
}

/// The encoded bytes of an image: a buffer view (range-checked), a base64 `data:` URI, or a
/// file inside the scene's folder.
fn image_bytes(ctx: &Ctx, buffers: &[Vec<u8>], img: &gltf::Image, what: &str) -> Result<Vec<u8>> {
    match img.source() {
        gltf::image::Source::View { view, .. } => {
            let buf = buffers
                .get(view.buffer().index())
                .map_or(&[][..], |b| &b[..]);
            view.offset()
                .checked_add(view.length())
                .and_then(|end| buf.get(view.offset()..end))
                .map(<[u8]>::to_vec)
                .ok_or_else(|| ctx.err(format!("{what}: buffer view out of its buffer's range")))
        }
        gltf::image::Source::Uri { uri, .. } => {
            if let Some(rest) = uri.strip_prefix("data:") {
                let (_, payload) = rest
                    .split_once(";base64,")
                    .ok_or_else(|| ctx.err(format!("{what}: only base64 data: URIs are read")))?;
                base64_decode(payload)
                    .ok_or_else(|| ctx.err(format!("{what}: invalid base64 in data: URI")))
            } else {
                let rel = safe_relative_uri(ctx, what, uri)?;
                let dir = ctx.path.parent().unwrap_or(Path::new(""));
                crate::io::read_confined(ctx.path, what, dir, &rel, None)
            }
        }
    }
}

/// What the document's materials use that is not modelled, one line per feature with the
/// number of materials using it.
fn unmodelled(doc: &gltf::Document) -> Vec<String> {
    let mut out = Vec::new();
    let count = |f: &dyn Fn(&gltf::Material) -> bool| doc.materials().filter(|m| f(m)).count();
    let features: [(&str, usize); 6] = [
        (
            "metallic-roughness (shading is diffuse)",
            count(&|m| {
                let p = m.pbr_metallic_roughness();
                p.metallic_factor() > 0.0 || p.metallic_roughness_texture().is_some()
            }),
        ),
        ("normalTexture", count(&|m| m.normal_texture().is_some())),
        (
            "occlusionTexture",
            count(&|m| m.occlusion_texture().is_some()),
        ),
        (
            "emissiveTexture",
            count(&|m| m.emissive_texture().is_some()),
        ),
        (
            "alphaMode BLEND (drawn opaque)",
            count(&|m| m.alpha_mode() == gltf::material::AlphaMode::Blend),
        ),
        (
            "base colour alpha (OPAQUE: ignored)",
            count(&|m| {
                m.alpha_mode() == gltf::material::AlphaMode::Opaque
                    && m.pbr_metallic_roughness().base_color_factor()[3] < 1.0
            }),
        ),
    ];
    for (f, n) in features {
        if n > 0 {
            out.push(format!(
                "{f}: {n} material{}",
                if n == 1 { "" } else { "s" }
            ));
        }
    }
    for e in doc.extensions_used() {
        let material_ext = e.starts_with("KHR_materials_") || e.starts_with("KHR_texture_");
        if material_ext && e != "KHR_materials_emissive_strength" {
            out.push(format!("extension {e}"));
        }
    }
    out
}

/// Reads a primitive's `TEXCOORD_n` (the set its material's base colour texture names) and
/// `COLOR_0` into the scene-wide per-vertex arrays (`nverts` entries each; zeros and white
/// where absent). Returns whether it had each.
pub(super) fn primitive_attributes(
    ctx: &Ctx,
    buffers: &[Vec<u8>],
    prim: &gltf::Primitive,
    nverts: usize,
    what: &str,
    app: &mut Appearance,
) -> Result<(bool, bool)> {
    let set = prim
        .material()
        .pbr_metallic_roughness()
        .base_color_texture()
        .map_or(0, |i| i.tex_coord());
    let uv = match prim.get(&gltf::Semantic::TexCoords(set)) {
        Some(acc) => Some(read_f32(
            ctx,
            buffers,
            &acc,
            &format!("{what} TEXCOORD_{set}"),
            &[Dimensions::Vec2],
        )?),
        None => None,
    };
    let color = match prim.get(&gltf::Semantic::Colors(0)) {
        Some(acc) => {
            let width = if acc.dimensions() == Dimensions::Vec3 {
                3
            } else {
                4
            };
            Some((
                width,
                read_f32(
                    ctx,
                    buffers,
                    &acc,
                    &format!("{what} COLOR_0"),
                    &[Dimensions::Vec3, Dimensions::Vec4],
                )?,
            ))
        }
        None => None,
    };
    let has = (uv.is_some(), color.is_some());
    match uv {
        Some(f) if f.len() == nverts * 2 => app
            .uv
            .extend(f.chunks_exact(2).map(|c| [c[0], c[1]].map(finite_or(0.0)))),
        Some(f) => {
            return Err(ctx.err(format!(
                "{what}: TEXCOORD_{set} has {} entries, POSITION {nverts}",
                f.len() / 2
            )))
        }
        None => app.uv.extend(std::iter::repeat_n([0.0; 2], nverts)),
    }
    match color {
        Some((w, f)) if f.len() == nverts * w => app.color.extend(
            f.chunks_exact(w)
                .map(|c| [c[0], c[1], c[2], if w == 4 { c[3] } else { 1.0 }].map(finite_or(1.0))),
        ),
        Some((w, f)) => {
            return Err(ctx.err(format!(
                "{what}: COLOR_0 has {} entries, POSITION {nverts}",
                f.len() / w
            )))
        }
        None => app.color.extend(std::iter::repeat_n([1.0; 4], nverts)),
    }
    Ok(has)
}

/// `x` when finite, else `d`.
fn finite_or(d: f32) -> impl Fn(f32) -> f32 {
    move |x| if x.is_finite() { x } else { d }
}
