//! The node stage of the glTF loader: the hierarchy (every node has at most one parent, no
//! cycle), the evaluation order (parents first), the drawn nodes of the default scene in its
//! traversal order, and each node's rest transform `T·R·S` (or matrix) with its channels and
//! morph weight range.

use super::anim::{Channel, Node, Trs};
use super::data::Ctx;
use crate::error::Result;
use glam::{Mat4, Quat, Vec3};

/// The node forest of a document.
pub(super) struct Hierarchy {
    /// Parent of every node.
    pub parent: Vec<Option<u32>>,
    /// Every node, parents before children (depth first from the roots).
    pub order: Vec<u32>,
    /// True for nodes of the drawn scene.
    pub drawn: Vec<bool>,
    /// Drawn nodes in the scene traversal's order (the scene's root list in order, each root's
    /// subtree depth first, children in their listed order): meshes, and so triangle ids, are
    /// numbered in this order.
    pub draw_order: Vec<u32>,
}

/// Reads the hierarchy and the drawn nodes: the default scene's (or the first scene's; with no
/// scene, every root).
pub(super) fn hierarchy(ctx: &Ctx, doc: &gltf::Document) -> Result<Hierarchy> {
    let all: Vec<gltf::Node> = doc.nodes().collect();
    let nn = all.len();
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
    let scene = doc.default_scene().or_else(|| doc.scenes().next());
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
    Ok(Hierarchy {
        parent,
        order,
        drawn,
        draw_order,
    })
}

/// The evaluated nodes: rest transform, the node's slice of `channels` (sorted by node) and its
/// morph weight range.
pub(super) fn nodes(
    ctx: &Ctx,
    doc: &gltf::Document,
    parent: &[Option<u32>],
    channels: &[Channel],
    weight_ranges: &[std::ops::Range<u32>],
) -> Result<Vec<Node>> {
    let mut nodes = Vec::with_capacity(parent.len());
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
    Ok(nodes)
}

/// True when node `n` or an ancestor has a channel of the clip (any property: a weights
/// channel on an ancestor counts, which errs towards `Rigid`).
pub(super) fn node_moves(nodes: &[Node], mut n: u32) -> bool {
    // Bounded by the node count: the hierarchy is acyclic (checked at load).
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
