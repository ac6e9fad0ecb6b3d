//! glTF 2.0 / GLB loader (Khronos glTF 2.0 specification, 2021): the default scene's node
//! hierarchy with world transforms `G(n) = G(parent) · T·R·S`, triangle primitives (lists,
//! strips and fans), node animation (T/R/S; STEP, LINEAR, CUBICSPLINE), skins and morph
//! targets, evaluated per frame by [`GltfAnimation`] (see `anim.rs` for the formulas).
//!
//! The `gltf` crate parses the JSON / GLB container and validates object references; buffers
//! are resolved and accessors decoded here with every range checked (`data.rs`), because the
//! crate's readers index without checks. Nothing is fetched from the network and external URIs
//! must stay inside the scene's folder. Only positions are loaded (the renderer shades with
//! geometric normals and a per-mesh colour).

mod anim;
mod container;
mod data;

pub use anim::GltfAnimation;

use crate::error::{Error, Result};
use crate::io::{ClipInfo, LoadInfo, LoadOptions, Loaded};
use crate::math::Aabb;
use crate::scene::{Camera, CameraTrack, Mesh, MeshMotion, MotionKind, Scene};
use anim::{Channel, Instance, Interp, Node, Prop, SkinBinding, Trs};
use data::{read_f32, read_u32, Ctx};
use glam::{Mat4, Quat, Vec3, Vec3A};
use gltf::accessor::Dimensions;
use gltf::json::validation::Validate;
use std::path::Path;
use std::sync::Arc;

/// Extensions that only touch materials, textures or lights: safe to ignore when required,
/// since only positions are loaded.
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

/// Triangles of a primitive from its index list and mode; `None` for non-triangle modes.
fn triangles_of(mode: gltf::mesh::Mode, idx: &[u32]) -> Option<Vec<[u32; 3]>> {
    use gltf::mesh::Mode;
    let n = idx.len();
    Some(match mode {
        Mode::Triangles => idx.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
        Mode::TriangleStrip => (0..n.saturating_sub(2))
            .map(|i| {
                if i % 2 == 0 {
                    [idx[i], idx[i + 1], idx[i + 2]]
                } else {
                    [idx[i + 1], idx[i], idx[i + 2]]
                }
            })
            .filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
            .collect(),
        Mode::TriangleFan => (1..n.saturating_sub(1))
            .map(|i| [idx[0], idx[i], idx[i + 1]])
            .filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
            .collect(),
        Mode::Points | Mode::Lines | Mode::LineLoop | Mode::LineStrip => return None,
    })
}

/// Reads a primitive's index list (or `0..count` when it has none).
fn indices_of(
    ctx: &Ctx,
    buffers: &[Vec<u8>],
    prim: &gltf::Primitive,
    nverts: usize,
    what: &str,
) -> Result<Vec<u32>> {
    let idx = match prim.indices() {
        Some(acc) => read_u32(
            ctx,
            buffers,
            &acc,
            &format!("{what} indices"),
            Dimensions::Scalar,
        )?,
        None => (0..nverts as u32).collect(),
    };
    if let Some((i, &v)) = idx.iter().enumerate().find(|(_, &v)| v as usize >= nverts) {
        return Err(ctx.err(format!(
            "{what}: index {i} is {v}, but the primitive has only {nverts} vertices"
        )));
    }
    Ok(idx)
}

fn vec3s(f: &[f32]) -> Vec<Vec3A> {
    f.chunks_exact(3)
        .map(|c| Vec3A::new(c[0], c[1], c[2]))
        .collect()
}

/// The clips of a file: each named animation is a clip; all unnamed animations together form
/// one clip `default` (exporters such as COLLADA2GLTF write one unnamed animation object per
/// node of a single clip).
fn clip_groups(doc: &gltf::Document) -> Vec<(String, Vec<usize>)> {
    let mut groups: Vec<(String, Vec<usize>)> = Vec::new();
    let mut unnamed: Option<usize> = None;
    for a in doc.animations() {
        match a.name().filter(|n| !n.is_empty()) {
            Some(n) => groups.push((n.to_string(), vec![a.index()])),
            None => match unnamed {
                Some(g) => groups[g].1.push(a.index()),
                None => {
                    unnamed = Some(groups.len());
                    groups.push(("default".to_string(), vec![a.index()]));
                }
            },
        }
    }
    groups
}

/// Decides which clip the options select: by name, then by index; `all` plays every
/// animation of the file together.
fn pick_clip(
    ctx: &Ctx,
    groups: &[(String, Vec<usize>)],
    opts: &LoadOptions,
) -> Result<Option<usize>> {
    let Some(sel) = opts.clip.as_deref() else {
        return Ok((!groups.is_empty()).then_some(0));
    };
    if let Some(i) = groups.iter().position(|g| g.0 == sel) {
        return Ok(Some(i));
    }
    if let Ok(i) = sel.parse::<usize>() {
        if i < groups.len() {
            return Ok(Some(i));
        }
    }
    if sel == "all" {
        return Ok(Some(usize::MAX));
    }
    let names: Vec<String> = groups
        .iter()
        .enumerate()
        .map(|(i, g)| format!("{i} `{}`", g.0))
        .collect();
    Err(ctx.err(format!(
        "no animation clip `{sel}`; the file has {} (or use `all`)",
        if names.is_empty() {
            "none".to_string()
        } else {
            names.join(", ")
        }
    )))
}

/// Reads one animation channel's sampler.
fn read_channel(
    ctx: &Ctx,
    buffers: &[Vec<u8>],
    ch: &gltf::animation::Channel,
    morph_targets_of_node: &[usize],
    what: &str,
) -> Result<Option<Channel>> {
    use gltf::animation::{Interpolation, Property};
    let node = ch.target().node().index();
    let sampler = ch.sampler();
    let (prop, width) = match ch.target().property() {
        Property::Translation => (Prop::Translation, 3),
        Property::Rotation => (Prop::Rotation, 4),
        Property::Scale => (Prop::Scale, 3),
        Property::MorphTargetWeights => (Prop::Weights, morph_targets_of_node[node]),
    };
    if width == 0 {
        return Ok(None);
    }
    let interp = match sampler.interpolation() {
        Interpolation::Step => Interp::Step,
        Interpolation::Linear => Interp::Linear,
        Interpolation::CubicSpline => Interp::Cubic,
    };
    let times = read_f32(
        ctx,
        buffers,
        &sampler.input(),
        &format!("{what} input"),
        &[Dimensions::Scalar],
    )?;
    if times.is_empty() {
        return Err(ctx.err(format!("{what}: sampler has no keys")));
    }
    if let Some(w) = times.windows(2).position(|w| w[1] < w[0]) {
        return Err(ctx.err(format!(
            "{what}: key times decrease at key {} ({} after {})",
            w + 1,
            times[w + 1],
            times[w]
        )));
    }
    let dims: &[Dimensions] = match prop {
        Prop::Translation | Prop::Scale => &[Dimensions::Vec3],
        Prop::Rotation => &[Dimensions::Vec4],
        Prop::Weights => &[Dimensions::Scalar],
    };
    let values = read_f32(
        ctx,
        buffers,
        &sampler.output(),
        &format!("{what} output"),
        dims,
    )?;
    let per_key = if interp == Interp::Cubic { 3 } else { 1 };
    let want = times.len() * per_key * width;
    if values.len() != want {
        return Err(ctx.err(format!(
            "{what}: {} output values for {} keys, expected {want}",
            values.len(),
            times.len()
        )));
    }
    Ok(Some(Channel {
        node: node as u32,
        prop,
        interp,
        times,
        values,
        width,
    }))
}

/// The motion class of a mesh instance, from the file: a skin makes it `Skinned`, animated
/// morph weights on its node `Morph`, an animated node at or above it `Rigid` (one affine
/// transform per frame), anything else `Static`. Decided from the selected clip's channels, not
/// by sampling.
fn instance_motion(skinned: bool, morphed: bool, node_animated: bool) -> MotionKind {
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

/// True when node `n` or an ancestor has a channel of the clip (any property: a weights
/// channel on an ancestor counts, which errs towards `Rigid`).
fn node_moves(nodes: &[Node], mut n: u32) -> bool {
    for _ in 0..=nodes.len() {
        let Some(node) = nodes.get(n as usize) else {
            return false;
        };
        if !node.channels.is_empty() {
            return true;
        }
        match node.parent {
            Some(p) => n = p,
            None => return false,
        }
    }
    false
}

fn build(
    ctx: &Ctx,
    doc: &gltf::Document,
    buffers: &[Vec<u8>],
    opts: &LoadOptions,
) -> Result<Loaded> {
    let mut warnings = Vec::new();
    let all: Vec<gltf::Node> = doc.nodes().collect();
    let nn = all.len();
    // Hierarchy: every node has at most one parent, and there is no cycle.
    let mut parent: Vec<Option<u32>> = vec![None; nn];
    for n in doc.nodes() {
        for c in n.children() {
            let ci = c.index();
            if parent[ci].is_some() || ci == n.index() {
                return Err(ctx.err(format!(
                    "node {ci} has more than one parent (the node hierarchy must be a forest)"
                )));
            }
            parent[ci] = Some(n.index() as u32);
        }
    }
    let mut order = Vec::with_capacity(nn);
    let mut stack: Vec<usize> = (0..nn).filter(|&i| parent[i].is_none()).rev().collect();
    while let Some(i) = stack.pop() {
        order.push(i as u32);
        let kids: Vec<usize> = all[i].children().map(|c| c.index()).collect();
        stack.extend(kids.into_iter().rev());
    }
    if order.len() != nn {
        return Err(ctx.err("the node hierarchy has a cycle"));
    }
    // Nodes drawn: the default scene's (or the first scene's; with no scene, every root).
    let scene = doc.default_scene().or_else(|| doc.scenes().next());
    // Drawn nodes in the scene traversal's order (the scene's root list in order, each root's
    // subtree depth first, children in their listed order): meshes, and so triangle ids, are
    // numbered in this order.
    let mut drawn = vec![false; nn];
    let mut draw_order = Vec::new();
    let mut stack: Vec<usize> = match &scene {
        Some(s) => s.nodes().map(|n| n.index()).collect(),
        None => (0..nn).filter(|&i| parent[i].is_none()).collect(),
    };
    stack.reverse();
    while let Some(i) = stack.pop() {
        if std::mem::replace(&mut drawn[i], true) {
            continue;
        }
        draw_order.push(i as u32);
        let kids: Vec<usize> = all[i].children().map(|c| c.index()).collect();
        stack.extend(kids.into_iter().rev());
    }

    // Morph weights per node.
    let mut weight_ranges = vec![0u32..0u32; nn];
    let mut default_weights = Vec::new();
    let mut targets_of_node = vec![0usize; nn];
    for n in doc.nodes() {
        let Some(m) = n.mesh() else { continue };
        let targets = m
            .primitives()
            .map(|p| p.morph_targets().len())
            .max()
            .unwrap_or(0);
        if targets == 0 {
            continue;
        }
        targets_of_node[n.index()] = targets;
        let start = default_weights.len() as u32;
        let w = n.weights().or(m.weights());
        for k in 0..targets {
            let v = w.and_then(|w| w.get(k)).copied().unwrap_or(0.0);
            default_weights.push(if v.is_finite() { v } else { 0.0 });
        }
        weight_ranges[n.index()] = start..default_weights.len() as u32;
    }

    // The clip.
    let groups = clip_groups(doc);
    let clip = pick_clip(ctx, &groups, opts)?;
    let mut per_anim: Vec<Vec<Channel>> = Vec::new();
    for a in doc.animations() {
        let mut chans = Vec::new();
        for (ci, ch) in a.channels().enumerate() {
            let what = format!(
                "animation {} `{}` channel {ci}",
                a.index(),
                name_or(a.name(), "animation", a.index())
            );
            if let Some(c) = read_channel(ctx, buffers, &ch, &targets_of_node, &what)? {
                chans.push(c);
            }
        }
        per_anim.push(chans);
    }
    let clips: Vec<ClipInfo> = groups
        .iter()
        .map(|(name, anims)| {
            let chans = anims.iter().flat_map(|&a| &per_anim[a]);
            ClipInfo {
                name: name.clone(),
                duration: chans
                    .clone()
                    .filter_map(|c| c.times.last().copied())
                    .fold(0.0, f32::max),
                channels: chans.count(),
            }
        })
        .collect();
    let mut channels: Vec<Channel> = match clip {
        Some(usize::MAX) => per_anim.into_iter().flatten().collect(),
        Some(c) => groups[c]
            .1
            .iter()
            .flat_map(|&a| std::mem::take(&mut per_anim[a]))
            .collect(),
        None => Vec::new(),
    };
    let duration = channels
        .iter()
        .filter_map(|c| c.times.last().copied())
        .fold(0.0, f32::max);
    let clip = clip.filter(|&c| c != usize::MAX);
    // Channels grouped per node, in file order within a node (later channels win).
    channels.sort_by_key(|c| c.node); // stable: file order kept within a node
    let mut nodes = Vec::with_capacity(nn);
    for n in doc.nodes() {
        let i = n.index();
        let start = channels.partition_point(|c| (c.node as usize) < i) as u32;
        let end = channels.partition_point(|c| (c.node as usize) <= i) as u32;
        let (rest, rest_matrix) = match n.transform() {
            gltf::scene::Transform::Matrix { matrix } => {
                let m = Mat4::from_cols_array_2d(&matrix);
                let (s, r, t) = m.to_scale_rotation_translation();
                (Trs { t, r, s }, m)
            }
            gltf::scene::Transform::Decomposed {
                translation,
                rotation,
                scale,
            } => {
                let trs = Trs {
                    t: Vec3::from(translation),
                    r: Quat::from_array(rotation).normalize(),
                    s: Vec3::from(scale),
                };
                (
                    trs,
                    Mat4::from_scale_rotation_translation(trs.s, trs.r, trs.t),
                )
            }
        };
        if !rest_matrix.is_finite() || !rest.r.is_finite() {
            return Err(ctx.err(format!("node {i}: transform is not finite")));
        }
        nodes.push(Node {
            parent: parent[i],
            rest,
            rest_matrix,
            channels: start..end,
            weights: weight_ranges[i].clone(),
        });
    }

    // Skins.
    struct SkinData {
        joints: Vec<u32>,
        ibm: Vec<Mat4>,
    }
    let mut skins = Vec::new();
    for s in doc.skins() {
        let joints: Vec<u32> = s.joints().map(|j| j.index() as u32).collect();
        let ibm = match s.inverse_bind_matrices() {
            Some(acc) => {
                let f = read_f32(
                    ctx,
                    buffers,
                    &acc,
                    &format!("skin {} inverse bind matrices", s.index()),
                    &[Dimensions::Mat4],
                )?;
                if f.len() < joints.len() * 16 {
                    return Err(ctx.err(format!(
                        "skin {}: {} inverse bind matrices for {} joints",
                        s.index(),
                        f.len() / 16,
                        joints.len()
                    )));
                }
                f.chunks_exact(16)
                    .take(joints.len())
                    .map(Mat4::from_cols_slice)
                    .collect()
            }
            None => vec![Mat4::IDENTITY; joints.len()],
        };
        skins.push(SkinData { joints, ibm });
    }

    // Mesh instances.
    let mut instances = Vec::new();
    let mut meshes = Vec::new();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    let mut nverts = 0usize;
    let mut max_joints = 0usize;
    let mut morph_targets = 0usize;
    let mut any_skinned = false;
    let mut mesh_motion = Vec::new();
    let mut shapes: std::collections::HashMap<(usize, usize), u32> = Default::default();
    for &ni in &draw_order {
        let n = &all[ni as usize];
        let Some(mesh) = n.mesh() else { continue };
        for prim in mesh.primitives() {
            let what = format!(
                "node {ni} mesh {} `{}` primitive {}",
                mesh.index(),
                name_or(mesh.name(), "mesh", mesh.index()),
                prim.index()
            );
            let Some(pos_acc) = prim.get(&gltf::Semantic::Positions) else {
                warnings.push(format!("{what}: no POSITION attribute, skipped"));
                continue;
            };
            let pos = vec3s(&read_f32(
                ctx,
                buffers,
                &pos_acc,
                &format!("{what} POSITION"),
                &[Dimensions::Vec3],
            )?);
            let idx = indices_of(ctx, buffers, &prim, pos.len(), &what)?;
            let Some(tris) = triangles_of(prim.mode(), &idx) else {
                warnings.push(format!(
                    "{what}: mode {:?} is not triangles, skipped",
                    prim.mode()
                ));
                continue;
            };
            // Morph targets.
            let targets = prim.morph_targets().len();
            let mut deltas = Vec::new();
            if targets > 0 {
                deltas.reserve(targets * pos.len());
                for (k, mt) in prim.morph_targets().enumerate() {
                    match mt.positions() {
                        Some(acc) => {
                            let d = vec3s(&read_f32(
                                ctx,
                                buffers,
                                &acc,
                                &format!("{what} morph target {k} POSITION"),
                                &[Dimensions::Vec3],
                            )?);
                            if d.len() != pos.len() {
                                return Err(ctx.err(format!(
                                    "{what}: morph target {k} has {} positions, the primitive {}",
                                    d.len(),
                                    pos.len()
                                )));
                            }
                            deltas.extend(d);
                        }
                        None => deltas.extend(std::iter::repeat_n(Vec3A::ZERO, pos.len())),
                    }
                }
                morph_targets = morph_targets.max(targets);
            }
            if targets > targets_of_node[ni as usize] {
                return Err(ctx.err(format!("{what}: inconsistent morph target counts")));
            }
            // Skin.
            let skin = match n.skin() {
                Some(s) if prim.get(&gltf::Semantic::Joints(0)).is_some() => {
                    let sd = &skins[s.index()];
                    let nj = sd.joints.len();
                    let mut sets = Vec::new();
                    let mut set = 0;
                    while let (Some(ja), Some(wa)) = (
                        prim.get(&gltf::Semantic::Joints(set)),
                        prim.get(&gltf::Semantic::Weights(set)),
                    ) {
                        let j = read_u32(
                            ctx,
                            buffers,
                            &ja,
                            &format!("{what} JOINTS_{set}"),
                            Dimensions::Vec4,
                        )?;
                        let w = read_f32(
                            ctx,
                            buffers,
                            &wa,
                            &format!("{what} WEIGHTS_{set}"),
                            &[Dimensions::Vec4],
                        )?;
                        if j.len() != pos.len() * 4 || w.len() != pos.len() * 4 {
                            return Err(ctx.err(format!(
                                "{what}: JOINTS_{set}/WEIGHTS_{set} count differs from POSITION's {}",
                                pos.len()
                            )));
                        }
                        sets.push((j, w));
                        set += 1;
                    }
                    if sets.is_empty() {
                        return Err(ctx.err(format!("{what}: JOINTS_0 without WEIGHTS_0")));
                    }
                    let k = sets.len() * 4;
                    let mut joints = Vec::with_capacity(pos.len() * k);
                    let mut weights = Vec::with_capacity(pos.len() * k);
                    for v in 0..pos.len() {
                        let start = weights.len();
                        for (js, ws) in &sets {
                            for c in 0..4 {
                                let (j, w) = (js[v * 4 + c], ws[v * 4 + c]);
                                if w != 0.0 && j as usize >= nj {
                                    return Err(ctx.err(format!(
                                        "{what}: vertex {v} uses joint {j}, the skin has {nj}"
                                    )));
                                }
                                if w < 0.0 {
                                    return Err(ctx.err(format!(
                                        "{what}: vertex {v} has a negative weight {w}"
                                    )));
                                }
                                joints.push(if w == 0.0 { 0 } else { j });
                                weights.push(w);
                            }
                        }
                        let sum: f32 = weights[start..].iter().sum();
                        if sum > 0.0 {
                            for w in &mut weights[start..] {
                                *w /= sum;
                            }
                        } else {
                            // No influence: follow the mesh node itself.
                            joints[start] = nj as u32;
                            weights[start] = 1.0;
                        }
                    }
                    max_joints = max_joints.max(nj + 1);
                    any_skinned = true;
                    Some(SkinBinding {
                        joint_nodes: sd.joints.clone(),
                        inverse_bind: sd.ibm.clone(),
                        k,
                        joints,
                        weights,
                    })
                }
                Some(_) => {
                    warnings.push(format!(
                        "{what}: node has a skin but the primitive has no JOINTS_0; drawn unskinned"
                    ));
                    None
                }
                None => None,
            };
            let first = u32::try_from(nverts)
                .ok()
                .filter(|f| f.checked_add(pos.len() as u32).is_some())
                .ok_or_else(|| ctx.err("more than 2³² vertices"))?;
            let t0 = triangles.len() as u32;
            triangles.extend(
                tris.iter()
                    .map(|t| [t[0] + first, t[1] + first, t[2] + first]),
            );
            let color = prim.material().pbr_metallic_roughness().base_color_factor();
            let color = [color[0], color[1], color[2]];
            let mut name = name_or(n.name(), "node", ni as usize);
            if let Some(mn) = mesh.name() {
                name = format!("{name}/{mn}");
            }
            if mesh.primitives().len() > 1 {
                name = format!("{name}#{}", prim.index());
            }
            meshes.push(Mesh {
                name,
                color: if color.iter().all(|c| c.is_finite()) {
                    color
                } else {
                    [0.8, 0.8, 0.8]
                },
                tris: t0..triangles.len() as u32,
                verts: first..first + pos.len() as u32,
            });
            nverts += pos.len();
            let next_shape = shapes.len() as u32;
            let shape = *shapes
                .entry((mesh.index(), prim.index()))
                .or_insert(next_shape);
            let morphed = targets > 0
                && channels
                    .iter()
                    .any(|c| c.node == ni && c.prop == Prop::Weights);
            mesh_motion.push(MeshMotion {
                kind: instance_motion(skin.is_some(), morphed, node_moves(&nodes, ni)),
                shape,
            });
            instances.push(Instance {
                node: ni,
                first_vertex: first,
                base: pos,
                deltas,
                targets,
                skin,
            });
        }
    }
    let document_triangles = doc
        .meshes()
        .flat_map(|m| m.primitives())
        .map(|p| {
            let count = p
                .indices()
                .or_else(|| p.get(&gltf::Semantic::Positions))
                .map_or(0, |a| a.count());
            use gltf::mesh::Mode;
            match p.mode() {
                Mode::Triangles => count / 3,
                Mode::TriangleStrip | Mode::TriangleFan => count.saturating_sub(2),
                _ => 0,
            }
        })
        .sum();

    // Nodes whose motion moves geometry: drawn mesh nodes, joints of the skins they use, and
    // the ancestors of both. Channels on other nodes (cameras, lights) leave the scene static.
    let mut moves_geometry = vec![false; nn];
    {
        let mut mark = |mut n: usize| {
            while !std::mem::replace(&mut moves_geometry[n], true) {
                match parent[n] {
                    Some(p) => n = p as usize,
                    None => break,
                }
            }
        };
        for inst in &instances {
            mark(inst.node as usize);
            if let Some(sk) = &inst.skin {
                for &j in &sk.joint_nodes {
                    mark(j as usize);
                }
            }
        }
    }
    let geometry_channels = channels
        .iter()
        .filter(|c| moves_geometry[c.node as usize])
        .count();
    let animated_weights = channels.iter().any(|c| c.prop == Prop::Weights);
    let motion = if geometry_channels == 0 {
        MotionKind::Static
    } else if animated_weights || (any_skinned && !channels.is_empty()) {
        MotionKind::Deforming
    } else {
        MotionKind::Rigid
    };
    let joints = skins.iter().map(|s| s.joints.len()).max().unwrap_or(0);
    let animation = Arc::new(GltfAnimation {
        nodes,
        order,
        channels,
        default_weights,
        instances,
        vertex_count: nverts,
        motion,
        max_joints,
        mesh_motion,
    });
    let fps = opts.fps.unwrap_or(crate::io::DEFAULT_FPS);
    let time_range = (0.0, duration);
    let scene_name = ctx
        .path
        .file_stem()
        .map_or_else(|| "gltf".to_string(), |s| s.to_string_lossy().into_owned());
    // Camera: the first perspective camera of the drawn nodes, else one framing the bounds.
    let cam_node = animation.order.iter().copied().find(|&i| {
        drawn[i as usize]
            && all[i as usize]
                .camera()
                .is_some_and(|c| matches!(c.projection(), gltf::camera::Projection::Perspective(_)))
    });
    let placeholder = CameraTrack::Fixed(Camera::framing(&Aabb::EMPTY, Vec3A::Z, 45.0));
    let mut scene = Scene::new(
        scene_name,
        meshes,
        triangles,
        animation.clone(),
        placeholder,
        time_range,
        fps,
    )?;
    scene.camera = match cam_node {
        Some(ci) => {
            let yfov = all[ci as usize]
                .camera()
                .and_then(|c| match c.projection() {
                    gltf::camera::Projection::Perspective(p) => Some(p.yfov()),
                    _ => None,
                })
                .filter(|y| y.is_finite() && *y > 0.0 && *y < std::f32::consts::PI)
                .unwrap_or(std::f32::consts::FRAC_PI_4);
            let at = |t: f32| {
                let m = animation.node_world(t, ci);
                let eye = m.transform_point3(Vec3::ZERO);
                let fwd = m.transform_vector3(Vec3::NEG_Z).normalize_or(Vec3::NEG_Z);
                let up = m.transform_vector3(Vec3::Y).normalize_or(Vec3::Y);
                Camera {
                    eye: eye.into(),
                    target: (eye + fwd).into(),
                    up: up.into(),
                    vfov_deg: yfov.to_degrees(),
                }
            };
            if animation.node_animated(ci) && duration > 0.0 {
                let n = ((duration * fps).ceil() as usize).clamp(1, 100_000);
                CameraTrack::Keys(
                    (0..=n)
                        .map(|k| {
                            let t = duration * k as f32 / n as f32;
                            (t, at(t))
                        })
                        .collect(),
                )
            } else {
                CameraTrack::Fixed(at(0.0))
            }
        }
        None => {
            let b = scene.animation_bounds(17);
            CameraTrack::Fixed(Camera::framing(&b, Vec3A::new(0.6, 0.4, 1.0), 40.0))
        }
    };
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
            document_triangles,
            joints,
            skins: skins.len(),
            morph_targets,
            clips,
            clip,
            frames: None,
            warnings,
            file_camera: cam_node.is_some(),
        },
    })
}
