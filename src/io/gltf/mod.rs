//! glTF 2.0 / GLB loader (Khronos glTF 2.0 specification, 2021): the default scene's node
//! hierarchy with world transforms `G(n) = G(parent) · T·R·S`, triangle primitives (lists,
//! strips and fans), node animation (T/R/S; STEP, LINEAR, CUBICSPLINE), skins and morph
//! targets, evaluated per frame by [`GltfAnimation`] (see `anim.rs` for the formulas).
//!
//! The `gltf` crate parses the JSON / GLB container and validates object references; buffers
//! are resolved and accessors decoded here with every range checked (`data.rs`), because the
//! crate's readers index without checks. Nothing is fetched from the network and external URIs
//! must stay inside the scene's folder. Positions, normals (`normals.rs`), materials
//! (`materials.rs`), texture coordinates and vertex colours are loaded.

mod anim;
mod camera;
mod clips;
mod container;
mod data;
mod lights;
mod materials;
mod meshes;
mod morphs;
mod nodes;
mod normals;
mod skins;

pub use anim::GltfAnimation;

use crate::error::{Error, Result};
use crate::io::{LoadInfo, LoadOptions, Loaded};
use crate::scene::{MotionKind, Scene};
use anim::{Channel, Instance, Prop};
use data::Ctx;
use gltf::json::validation::Validate;
use std::path::Path;
use std::sync::Arc;

/// Extensions that only touch materials, textures or lights: safe to ignore when required
/// (the geometry is right without them; `dynray info` lists the material ones as unmodelled).
const IGNORABLE_EXTENSIONS: &[&str] = &[
    "KHR_lights_punctual",
    "KHR_materials_pbrSpecularGlossiness",
    "KHR_materials_unlit",
    "KHR_materials_transmission",
    "KHR_materials_ior",
    "KHR_materials_emissive_strength",
    "KHR_materials_volume",
    "KHR_materials_specular",
    "KHR_materials_clearcoat",
    "KHR_materials_sheen",
    "KHR_materials_iridescence",
    "KHR_materials_anisotropy",
    "KHR_materials_dispersion",
    "KHR_materials_variants",
    "KHR_texture_transform",
    "KHR_texture_basisu",
    "EXT_texture_webp",
    "MSFT_texture_dds",
    // Positions may then be normalised or plain integers; the accessor decoder handles both.
    "KHR_mesh_quantization",
];

/// Loads a `.gltf` or `.glb` file.
pub fn load(path: &Path, opts: &LoadOptions) -> Result<Loaded> {
    let bytes = container::read_file(path)?;
    load_bytes(path, &bytes, opts)
}

/// Loads glTF from bytes; `path` names the file in errors and locates external buffers.
///
/// Every range is validated before it is indexed, so this should never panic. As a last
/// resort against a panic inside the `gltf` crate on input we did not foresee, the load runs
/// under `catch_unwind` and a panic becomes an [`Error::InvalidFile`] (the fuzz targets run
/// with a panic hook that aborts, so such panics are still found and fixed).
pub fn load_bytes(path: &Path, bytes: &[u8], opts: &LoadOptions) -> Result<Loaded> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        load_bytes_unguarded(path, bytes, opts)
    })) {
        Ok(r) => r,
        Err(_) => Err(Error::invalid_file(
            path,
            "malformed glTF made the parser panic (a dynray bug: please report the file)",
        )),
    }
}

fn load_bytes_unguarded(path: &Path, bytes: &[u8], opts: &LoadOptions) -> Result<Loaded> {
    let ctx = Ctx { path };
    let container::Container { root, blob, glb } = container::parse(&ctx, bytes)?;
    for ext in &root.extensions_required {
        if !IGNORABLE_EXTENSIONS.contains(&ext.as_str()) {
            return Err(Error::Unsupported(format!(
                "{}: required extension {ext} is not supported{}",
                path.display(),
                if ext.contains("draco") || ext.contains("meshopt") {
                    " (compressed geometry: decompress it first, e.g. with gltf-transform)"
                } else {
                    ""
                }
            )));
        }
    }
    // gltf-json's primitive validation indexes `accessors[POSITION]` unchecked: check first.
    for (mi, m) in root.meshes.iter().enumerate() {
        for (pi, p) in m.primitives.iter().enumerate() {
            for (sem, acc) in &p.attributes {
                if acc.value() >= root.accessors.len() {
                    return Err(ctx.err(format!(
                        "invalid glTF: meshes[{mi}].primitives[{pi}].attributes[{:?}]: accessor {} \
                         out of range",
                        sem,
                        acc.value()
                    )));
                }
            }
        }
    }
    let mut errors = Vec::new();
    root.validate(&root, gltf::json::Path::new, &mut |p, e| {
        let p = p();
        // Accessor min/max are only needed by GPU loaders; extensions were checked above.
        // An accessor without bufferView is zeros (sparse may fill it, §3.6.2.3); a texture
        // without source is valid (§5.29) and textures are not read.
        let missing = e == gltf::json::validation::Error::Missing;
        let s = p.as_str();
        let ignorable = s.starts_with("extensionsRequired")
            || ((s.ends_with(".min") || s.ends_with(".max")) && missing)
            || (missing && s.starts_with("accessors[") && s.ends_with("].bufferView"))
            || (missing && s.starts_with("textures[") && s.ends_with("].source"));
        if !ignorable {
            errors.push(format!("{}: {e}", p.as_str()));
        }
    });
    // gltf-json's `Animation::validate` skips channel targets; an invalid one would panic
    // in `Target::property()`.
    for (ai, a) in root.animations.iter().enumerate() {
        for (ci, ch) in a.channels.iter().enumerate() {
            if ch.target.node.value() >= root.nodes.len() {
                errors.push(format!(
                    "animations[{ai}].channels[{ci}].target.node: out of range"
                ));
            }
            if !matches!(ch.target.path, gltf::json::validation::Checked::Valid(_)) {
                errors.push(format!(
                    "animations[{ai}].channels[{ci}].target.path: invalid"
                ));
            }
        }
    }
    if !errors.is_empty() {
        let n = errors.len();
        errors.truncate(3);
        return Err(ctx.err(format!(
            "invalid glTF ({n} problem{}): {}",
            if n == 1 { "" } else { "s" },
            errors.join("; ")
        )));
    }
    let doc = gltf::Document::from_json_without_validation(root);
    data::check_image_uris(&ctx, &doc)?;
    let buffers = data::load_buffers(&ctx, &doc, blob, glb)?;
    build(&ctx, &doc, &buffers, opts)
}

fn name_or(n: Option<&str>, kind: &str, i: usize) -> String {
    match n {
        Some(s) if !s.is_empty() => s.to_string(),
        _ => format!("{kind}{i}"),
    }
}

/// The motion class of a mesh instance, from the file: a skin makes it `Skinned`, animated
/// morph weights on its node `Morph`, an animated node at or above it `Rigid` (one affine
/// transform per frame), anything else `Static`. Decided from the selected clip's channels, not
/// by sampling.
pub(super) fn instance_motion(skinned: bool, morphed: bool, node_animated: bool) -> MotionKind {
    if skinned {
        MotionKind::Skinned
    } else if morphed {
        MotionKind::Morph
    } else if node_animated {
        MotionKind::Rigid
    } else {
        MotionKind::Static
    }
}

/// The scene's motion: static when no channel moves geometry (drawn mesh nodes, the joints of
/// their skins and the ancestors of both), deforming with animated weights or skins, else rigid.
fn scene_motion(
    instances: &[Instance],
    parent: &[Option<u32>],
    channels: &[Channel],
    any_skinned: bool,
) -> MotionKind {
    let mut moves_geometry = vec![false; parent.len()];
    let mut mark = |mut n: usize| {
        while !std::mem::replace(&mut moves_geometry[n], true) {
            match parent[n] {
                Some(p) => n = p as usize,
                None => break,
            }
        }
    };
    for inst in instances {
        mark(inst.node as usize);
        if let Some(sk) = &inst.skin {
            for &j in &sk.joint_nodes {
                mark(j as usize);
            }
        }
    }
    let geometry_channels = channels
        .iter()
        .filter(|c| moves_geometry[c.node as usize])
        .count();
    let animated_weights = channels.iter().any(|c| c.prop == Prop::Weights);
    if geometry_channels == 0 {
        MotionKind::Static
    } else if animated_weights || (any_skinned && !channels.is_empty()) {
        MotionKind::Deforming
    } else {
        MotionKind::Rigid
    }
}

/// Builds the scene from a validated document, stage by stage: nodes, morph weights, the clip,
/// node transforms, skins, meshes, then the animation and the camera.
fn build(
    ctx: &Ctx,
    doc: &gltf::Document,
    buffers: &[Vec<u8>],
    opts: &LoadOptions,
) -> Result<Loaded> {
    let mut warnings = Vec::new();
    let h = nodes::hierarchy(ctx, doc)?;
    let mw = morphs::morph_weights(doc);
    let clip = clips::read_clip(ctx, doc, buffers, opts, &mw.targets_of_node)?;
    let nodes = nodes::nodes(ctx, doc, &h.parent, &clip.channels, &mw.weight_ranges)?;
    let skins = skins::read_skins(ctx, doc, buffers)?;
    let mut app = materials::read_appearance(ctx, doc, buffers, &mut warnings);
    let m = meshes::read_meshes(
        ctx,
        doc,
        &meshes::MeshInputs {
            buffers,
            draw_order: &h.draw_order,
            skins: &skins,
            targets_of_node: &mw.targets_of_node,
            channels: &clip.channels,
            nodes: &nodes,
        },
        &mut app,
        &mut warnings,
    )?;
    let motion = scene_motion(&m.instances, &h.parent, &clip.channels, m.any_skinned);
    let joints = skins.iter().map(|s| s.joints.len()).max().unwrap_or(0);
    let animation = Arc::new(GltfAnimation {
        nodes,
        order: h.order,
        channels: clip.channels,
        default_weights: mw.default_weights,
        instances: m.instances,
        vertex_count: m.nverts,
        motion,
        max_joints: m.max_joints,
        mesh_motion: m.mesh_motion,
        normal_meshes: m
            .normal_meshes
            .iter()
            .any(|&b| b)
            .then_some(m.normal_meshes),
    });
    let fps = opts.fps.unwrap_or(crate::io::DEFAULT_FPS);
    let scene_name = ctx
        .path
        .file_stem()
        .map_or_else(|| "gltf".to_string(), |s| s.to_string_lossy().into_owned());
    let cameras = camera::camera_nodes(doc, &animation, &h.drawn, clip.duration, fps);
    let mut scene = Scene::new(
        scene_name,
        m.meshes,
        m.triangles,
        animation.clone(),
        camera::placeholder(),
        (0.0, clip.duration),
        fps,
    )?;
    scene.set_appearance(app)?;
    scene.set_camera(camera::camera_track(&scene, &cameras));
    let bounds = scene.animation_bounds(1);
    let timing = (clip.duration, fps);
    scene.set_lights(lights::read_lights(
        doc,
        &animation,
        &h.drawn,
        timing,
        &bounds,
        &mut warnings,
    ));
    Ok(Loaded {
        scene,
        info: LoadInfo {
            format: if ctx
                .path
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("glb"))
            {
                "glTF 2.0 (binary)"
            } else {
                "glTF 2.0"
            }
            .to_string(),
            document_triangles: meshes::document_triangles(doc),
            joints,
            skins: skins.len(),
            morph_targets: m.morph_targets,
            clips: clip.clips,
            clip: clip.clip,
            frames: None,
            warnings,
            file_camera: !cameras.is_empty(),
            cameras,
        },
    })
}
