//! The morph target stage of the glTF loader (glTF 2.0 §3.7.2.2, `p = p₀ + Σₖ wₖ·δₖ`): default
//! weights per node (the node's, else the mesh's, else 0) and each primitive's target deltas.

use super::data::{read_f32, Ctx};
use super::meshes::vec3s;
use crate::error::Result;
use glam::Vec3A;
use gltf::accessor::Dimensions;

/// Default morph weights of every node with morph targets.
pub(super) struct MorphWeights {
    /// Each node's range in `default_weights`.
    pub weight_ranges: Vec<std::ops::Range<u32>>,
    pub default_weights: Vec<f32>,
    /// Morph targets of each node's mesh (the largest count over its primitives).
    pub targets_of_node: Vec<usize>,
}

/// Reads the default weights of every node.
pub(super) fn morph_weights(doc: &gltf::Document) -> MorphWeights {
    let nn = doc.nodes().len();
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
    MorphWeights {
        weight_ranges,
        default_weights,
        targets_of_node,
    }
}

/// The position deltas of every morph target of `prim`, target-major (`targets · nverts`;
/// a target without POSITION adds zeros).
pub(super) fn position_deltas(
    ctx: &Ctx,
    buffers: &[Vec<u8>],
    prim: &gltf::Primitive,
    nverts: usize,
    what: &str,
) -> Result<Vec<Vec3A>> {
    let targets = prim.morph_targets().len();
    let mut deltas = Vec::new();
    if targets == 0 {
        return Ok(deltas);
    }
    deltas.reserve(targets * nverts);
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
                if d.len() != nverts {
                    return Err(ctx.err(format!(
                        "{what}: morph target {k} has {} positions, the primitive {}",
                        d.len(),
                        nverts
                    )));
                }
                deltas.extend(d);
            }
            None => deltas.extend(std::iter::repeat_n(Vec3A::ZERO, nverts)),
        }
    }
    Ok(deltas)
}
