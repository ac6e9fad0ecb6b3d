//! The file's shading normals (glTF 2.0 §3.7.2.1 `NORMAL`, §3.7.2.2 morph target `NORMAL`
//! deltas), read per primitive and moved per frame like the positions:
//! `n = N · (n₀ + Σₖ wₖ·δₖ)`, normalised, where `N` is the **normal matrix** of the vertex's
//! transform `M` (its node's world matrix, or the skin's blend `Σᵢ wᵢ · G(jointᵢ) · IBMᵢ`).
//!
//! `N` is the inverse transpose of `M`'s linear part `A`, computed as its cofactor matrix
//! `cof(A) = det(A)·A⁻ᵀ` (columns `a₁×a₂, a₂×a₀, a₀×a₁` for the columns `aᵢ` of `A`) times the
//! sign of `det(A)`: the same direction after normalisation, no division, and defined for a
//! singular `A` (a zero scale; the normal is then zero and the renderer falls back to the
//! geometric normal). We use it, not the common shortcut of transforming by `A` and
//! renormalising, because that shortcut is wrong as soon as a joint or node has a non-uniform
//! scale (it tilts normals towards the stretched axis), and the cost is three cross products per
//! vertex. For the blend of rigid joints it is the normal of the blended linear map, which is
//! what linear blend skinning of the positions implies (ignoring the weights' variation along
//! the surface, as every renderer does).
//!
//! **Validation.** An accessor that cannot be read (out of its buffer, wrong type, a value that
//! is not finite) is an error like any other attribute's. A `NORMAL` or morph `NORMAL` whose
//! count differs from `POSITION`'s is the documented fallback: a warning (`dynray info`) and the
//! primitive's normals are computed from its triangles instead.

use super::anim::{add_morph_deltas, Instance, Node, Scratch};
use super::data::{read_f32, Ctx};
use super::meshes::vec3s;
use crate::error::Result;
use glam::{Mat4, Vec3A};
use gltf::accessor::Dimensions;

/// The file normals of a primitive and its morph targets' normal deltas (target-major; empty
/// when no target has any); both empty when the primitive has none or their count is not
/// POSITION's (then a warning says why).
pub(super) fn read_normals(
    ctx: &Ctx,
    buffers: &[Vec<u8>],
    prim: &gltf::Primitive,
    nverts: usize,
    what: &str,
    warnings: &mut Vec<String>,
) -> Result<(Vec<Vec3A>, Vec<Vec3A>)> {
    let none = (Vec::new(), Vec::new());
    let Some(acc) = prim.get(&gltf::Semantic::Normals) else {
        return Ok(none);
    };
    let read = |acc: &gltf::Accessor, name: &str| -> Result<Vec<Vec3A>> {
        Ok(vec3s(&read_f32(
            ctx,
            buffers,
            acc,
            &format!("{what} {name}"),
            &[Dimensions::Vec3],
        )?))
    };
    // The decoder has refused non-finite values already.
    let unusable = |name: &str, v: &[Vec3A]| {
        (v.len() != nverts).then(|| format!("{name} has {} entries, POSITION {nverts}", v.len()))
    };
    let fallback = |why: String, warnings: &mut Vec<String>| {
        warnings.push(format!(
            "{what}: {why}; its normals are computed from the triangles instead"
        ));
    };
    let normals = read(&acc, "NORMAL")?;
    if let Some(why) = unusable("NORMAL", &normals) {
        fallback(why, warnings);
        return Ok(none);
    }
    let mut deltas = Vec::new();
    let targets = prim.morph_targets().len();
    if prim.morph_targets().any(|t| t.normals().is_some()) {
        deltas.reserve(targets * nverts);
        for (k, mt) in prim.morph_targets().enumerate() {
            match mt.normals() {
                Some(acc) => {
                    let name = format!("morph target {k} NORMAL");
                    let d = read(&acc, &name)?;
                    if let Some(why) = unusable(&name, &d) {
                        fallback(why, warnings);
                        return Ok(none);
                    }
                    deltas.extend(d);
                }
                None => deltas.extend(std::iter::repeat_n(Vec3A::ZERO, nverts)),
            }
        }
    }
    let unit = normals.iter().map(|n| n.normalize_or_zero()).collect();
    Ok((unit, deltas))
}

/// The normal matrix of `m`'s linear part up to a positive factor (see the module docs),
/// applied to `n`.
#[inline]
fn normal_transform(m: &Mat4, n: Vec3A) -> Vec3A {
    let (a, b, c) = (
        Vec3A::from(m.x_axis.truncate()),
        Vec3A::from(m.y_axis.truncate()),
        Vec3A::from(m.z_axis.truncate()),
    );
    let (bc, ca, ab) = (b.cross(c), c.cross(a), a.cross(b));
    let r = bc * n.x + ca * n.y + ab * n.z;
    if a.dot(bc) < 0.0 {
        -r
    } else {
        r
    }
}

/// Writes every instance's file normals, morphed, skinned or transformed by its node, into
/// `out` (see the module docs); `s` holds the node matrices and morph weights of the time.
pub(super) fn write_normals(
    instances: &[Instance],
    nodes: &[Node],
    s: &mut Scratch,
    out: &mut [Vec3A],
) {
    for inst in instances {
        let n = inst.normals.len();
        let first = inst.first_vertex as usize;
        let Some(dst) = out.get_mut(first..first + n).filter(|_| n > 0) else {
            continue;
        };
        dst.copy_from_slice(&inst.normals);
        let node = &nodes[inst.node as usize];
        if !inst.normal_deltas.is_empty() {
            let w = &s.weights[node.weights.start as usize..node.weights.end as usize];
            add_morph_deltas(dst, &inst.normal_deltas, w, inst.targets);
        }
        let node_world = s.world[inst.node as usize];
        match &inst.skin {
            None => {
                for p in dst.iter_mut() {
                    *p = normal_transform(&node_world, *p).normalize_or_zero();
                }
            }
            Some(sk) => {
                let mats = sk.joint_matrices(&s.world, node_world, &mut s.joints);
                for (v, p) in dst.iter_mut().enumerate() {
                    *p = normal_transform(&sk.blend(mats, v), *p).normalize_or_zero();
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{Quat, Vec3};

    /// The normal matrix keeps normals perpendicular to transformed tangents under a
    /// non-uniform scale, a rotation and a mirror, where transforming by the matrix would not.
    #[test]
    fn normals_stay_perpendicular_to_transformed_tangents() {
        let n = Vec3A::new(1.0, 1.0, 0.0).normalize();
        let tangent = Vec3A::new(1.0, -1.0, 0.0);
        for m in [
            Mat4::from_scale(Vec3::new(3.0, 1.0, 0.5)),
            Mat4::from_scale_rotation_translation(
                Vec3::new(2.0, 0.7, 1.0),
                Quat::from_rotation_z(0.6),
                Vec3::new(4.0, 5.0, 6.0),
            ),
            Mat4::from_scale(Vec3::new(-1.0, 2.0, 1.0)),
        ] {
            let t = Vec3A::from(m.transform_vector3(tangent.into()));
            let nn = normal_transform(&m, n);
            assert!(nn.dot(t).abs() < 1e-5 * nn.length() * t.length(), "{m:?}");
            // Same side as the inverse transpose.
            let it = Vec3A::from(m.inverse().transpose().transform_vector3(n.into()));
            assert!(nn.dot(it) > 0.0, "{m:?}");
        }
        // The shortcut would tilt it: (3, 1, 0)·(3, −1, 0) ≠ 0.
        let m = Mat4::from_scale(Vec3::new(3.0, 1.0, 1.0));
        let shortcut = Vec3A::from(m.transform_vector3(n.into()));
        let t = Vec3A::from(m.transform_vector3(tangent.into()));
        assert!(shortcut.dot(t).abs() > 1.0);
    }
}
