//! The mesh stage of the glTF loader: every triangle primitive of every drawn node, in the
//! scene's draw order, becomes one [`Mesh`] (triangle lists, strips and fans; other modes are
//! skipped with a warning) and one animated [`Instance`] (base positions, morph deltas, skin,
//! file normals).

use super::anim::{Channel, Instance, Node, Prop};
use super::data::{read_f32, read_u32, Ctx};
use super::skins::SkinData;
use super::{instance_motion, materials, morphs, name_or, nodes, normals, skins};
use crate::error::Result;
use crate::scene::{Appearance, Mesh, MeshMotion};
use glam::Vec3A;
use gltf::accessor::Dimensions;

/// The drawn meshes of a document.
#[derive(Default)]
pub(super) struct Meshes {
    pub instances: Vec<Instance>,
    pub meshes: Vec<Mesh>,
    pub triangles: Vec<[u32; 3]>,
    pub nverts: usize,
    /// Largest joint count of a skin used, plus one (the mesh node itself).
    pub max_joints: usize,
    /// Largest morph target count of a drawn primitive.
    pub morph_targets: usize,
    pub any_skinned: bool,
    pub mesh_motion: Vec<MeshMotion>,
    /// Which meshes have usable file normals.
    pub normal_meshes: Vec<bool>,
    /// True when some primitive has texture coordinates / vertex colours.
    pub any_uv: bool,
    pub any_color: bool,
}

/// What the mesh stage reads from the earlier stages.
pub(super) struct MeshInputs<'a> {
    pub buffers: &'a [Vec<u8>],
    pub draw_order: &'a [u32],
    pub skins: &'a [SkinData],
    pub targets_of_node: &'a [usize],
    pub channels: &'a [Channel],
    pub nodes: &'a [Node],
}

/// Reads every triangle primitive of the drawn nodes.
pub(super) fn read_meshes(
    ctx: &Ctx,
    doc: &gltf::Document,
    inp: &MeshInputs,
    app: &mut Appearance,
    warnings: &mut Vec<String>,
) -> Result<Meshes> {
    let all: Vec<gltf::Node> = doc.nodes().collect();
    let mut out = Meshes::default();
    let mut shapes: std::collections::HashMap<(usize, usize), u32> = Default::default();
    for &ni in inp.draw_order {
        let n = &all[ni as usize];
        let Some(mesh) = n.mesh() else { continue };
        for prim in mesh.primitives() {
            let what = format!(
                "node {ni} mesh {} `{}` primitive {}",
                mesh.index(),
                name_or(mesh.name(), "mesh", mesh.index()),
                prim.index()
            );
            read_primitive(
                ctx,
                inp,
                (ni, n, &mesh, &prim),
                &what,
                &mut shapes,
                (&mut out, app),
                warnings,
            )?;
        }
    }
    if !out.any_uv {
        app.uv = Vec::new();
    }
    if !out.any_color {
        app.color = Vec::new();
    }
    Ok(out)
}

/// Reads one primitive of node `ni` into `out` (skipped with a warning when it has no
/// POSITION or is not made of triangles).
#[allow(clippy::too_many_arguments)]
fn read_primitive(
    ctx: &Ctx,
    inp: &MeshInputs,
    (ni, n, mesh, prim): (u32, &gltf::Node, &gltf::Mesh, &gltf::Primitive),
    what: &str,
    shapes: &mut std::collections::HashMap<(usize, usize), u32>,
    (out, app): (&mut Meshes, &mut Appearance),
    warnings: &mut Vec<String>,
) -> Result<()> {
    let buffers = inp.buffers;
    let Some(pos_acc) = prim.get(&gltf::Semantic::Positions) else {
        warnings.push(format!("{what}: no POSITION attribute, skipped"));
        return Ok(());
    };
    let pos = vec3s(&read_f32(
        ctx,
        buffers,
        &pos_acc,
        &format!("{what} POSITION"),
        &[Dimensions::Vec3],
    )?);
    let idx = indices_of(ctx, buffers, prim, pos.len(), what)?;
    let Some(tris) = triangles_of(prim.mode(), &idx) else {
        warnings.push(format!(
            "{what}: mode {:?} is not triangles, skipped",
            prim.mode()
        ));
        return Ok(());
    };
    let targets = prim.morph_targets().len();
    let deltas = morphs::position_deltas(ctx, buffers, prim, pos.len(), what)?;
    let (normals, normal_deltas) =
        normals::read_normals(ctx, buffers, prim, pos.len(), what, warnings)?;
    out.morph_targets = out.morph_targets.max(targets);
    if targets > inp.targets_of_node[ni as usize] {
        return Err(ctx.err(format!("{what}: inconsistent morph target counts")));
    }
    let skin = match n.skin() {
        Some(s) if prim.get(&gltf::Semantic::Joints(0)).is_some() => {
            let sd = &inp.skins[s.index()];
            let b = skins::bind(ctx, buffers, prim, sd, pos.len(), what)?;
            out.max_joints = out.max_joints.max(sd.joints.len() + 1);
            out.any_skinned = true;
            Some(b)
        }
        Some(_) => {
            warnings.push(format!(
                "{what}: node has a skin but the primitive has no JOINTS_0; drawn unskinned"
            ));
            None
        }
        None => None,
    };
    let first = u32::try_from(out.nverts)
        .ok()
        .filter(|f| f.checked_add(pos.len() as u32).is_some())
        .ok_or_else(|| ctx.err("more than 2³² vertices"))?;
    let t0 = out.triangles.len() as u32;
    out.triangles.extend(
        tris.iter()
            .map(|t| [t[0] + first, t[1] + first, t[2] + first]),
    );
    let (has_uv, has_color) =
        materials::primitive_attributes(ctx, buffers, prim, pos.len(), what, app)?;
    out.any_uv |= has_uv;
    out.any_color |= has_color;
    let material = prim.material().index();
    app.mesh_material.push(material.map(|m| m as u32));
    let color = prim.material().pbr_metallic_roughness().base_color_factor();
    // The eye-light mode's flat colour: the factor times the texture's mean.
    let tex_mean = material
        .and_then(|m| app.materials.get(m)?.base_texture)
        .and_then(|r| app.textures.get(r.texture as usize)?.image)
        .and_then(|i| app.images.get(i as usize))
        .map_or([1.0; 3], |img| img.mean_linear());
    let color = [0, 1, 2].map(|k| color[k] * tex_mean[k]);
    let mut name = name_or(n.name(), "node", ni as usize);
    if let Some(mn) = mesh.name() {
        name = format!("{name}/{mn}");
    }
    if mesh.primitives().len() > 1 {
        name = format!("{name}#{}", prim.index());
    }
    out.meshes.push(Mesh {
        name,
        color: if color.iter().all(|c| c.is_finite()) {
            color
        } else {
            [0.8, 0.8, 0.8]
        },
        tris: t0..out.triangles.len() as u32,
        verts: first..first + pos.len() as u32,
    });
    out.nverts += pos.len();
    let next_shape = shapes.len() as u32;
    let shape = *shapes
        .entry((mesh.index(), prim.index()))
        .or_insert(next_shape);
    let morphed = targets > 0
        && inp
            .channels
            .iter()
            .any(|c| c.node == ni && c.prop == Prop::Weights);
    out.mesh_motion.push(MeshMotion {
        kind: instance_motion(skin.is_some(), morphed, nodes::node_moves(inp.nodes, ni)),
        shape,
    });
    out.normal_meshes.push(!normals.is_empty());
    out.instances.push(Instance {
        node: ni,
        first_vertex: first,
        base: pos,
        deltas,
        targets,
        skin,
        normals,
        normal_deltas,
    });
    Ok(())
}

/// Triangles over all triangle primitives of the file's meshes (each primitive once, however
/// many nodes draw it).
pub(super) fn document_triangles(doc: &gltf::Document) -> usize {
    doc.meshes()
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
        .sum()
}

/// Triangles of a primitive from its index list and mode; `None` for non-triangle modes.
pub(super) fn triangles_of(mode: gltf::mesh::Mode, idx: &[u32]) -> Option<Vec<[u32; 3]>> {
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
pub(super) fn indices_of(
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

pub(super) fn vec3s(f: &[f32]) -> Vec<Vec3A> {
    f.chunks_exact(3)
        .map(|c| Vec3A::new(c[0], c[1], c[2]))
        .collect()
}
