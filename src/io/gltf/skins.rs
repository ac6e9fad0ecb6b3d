//! The skin stage of the glTF loader (glTF 2.0 §3.7.3, `p' = Σᵢ wᵢ · (G(jointᵢ) · IBMᵢ) · p`):
//! each skin's joints and inverse bind matrices, and each skinned primitive's joint indices and
//! weights over all its `JOINTS_n`/`WEIGHTS_n` sets, normalised per vertex.

use super::anim::SkinBinding;
use super::data::{read_f32, read_u32, Ctx};
use crate::error::Result;
use glam::Mat4;
use gltf::accessor::Dimensions;

/// One skin of the file.
pub(super) struct SkinData {
    pub joints: Vec<u32>,
    pub ibm: Vec<Mat4>,
}

/// Reads every skin (missing inverse bind matrices are identities).
pub(super) fn read_skins(
    ctx: &Ctx,
    doc: &gltf::Document,
    buffers: &[Vec<u8>],
) -> Result<Vec<SkinData>> {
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
    Ok(skins)
}

/// The skin binding of a primitive of `nverts` vertices drawn with skin `sd`: every
/// `JOINTS_n`/`WEIGHTS_n` pair, `k = 4·sets` influences per vertex, weights normalised; a vertex
/// with no weight follows the mesh node itself (joint `nj`).
pub(super) fn bind(
    ctx: &Ctx,
    buffers: &[Vec<u8>],
    prim: &gltf::Primitive,
    sd: &SkinData,
    nverts: usize,
    what: &str,
) -> Result<SkinBinding> {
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
        if j.len() != nverts * 4 || w.len() != nverts * 4 {
            return Err(ctx.err(format!(
                "{what}: JOINTS_{set}/WEIGHTS_{set} count differs from POSITION's {nverts}"
            )));
        }
        sets.push((j, w));
        set += 1;
    }
    if sets.is_empty() {
        return Err(ctx.err(format!("{what}: JOINTS_0 without WEIGHTS_0")));
    }
    let k = sets.len() * 4;
    let mut joints = Vec::with_capacity(nverts * k);
    let mut weights = Vec::with_capacity(nverts * k);
    for v in 0..nverts {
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
                    return Err(ctx.err(format!("{what}: vertex {v} has a negative weight {w}")));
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
    Ok(SkinBinding {
        joint_nodes: sd.joints.clone(),
        inverse_bind: sd.ibm.clone(),
        k,
        joints,
        weights,
    })
}
