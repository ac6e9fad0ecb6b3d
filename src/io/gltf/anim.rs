//! Evaluation of a loaded glTF animation at time `t`, following the glTF 2.0 specification:
//! §3.11 animation samplers (STEP; LINEAR with spherical linear interpolation for rotations;
//! CUBICSPLINE Hermite `p(s) = (2s³−3s²+1)p₀ + (s³−2s²+s)Δt·b₀ + (−2s³+3s²)p₁ + (s³−s²)Δt·a₁`
//! with out-tangent `b₀`, in-tangent `a₁`, `Δt = t₁−t₀`), §3.5.3 node transforms
//! `M = T·R·S` composed parent-first, §3.7.3 skinning
//! `p' = Σᵢ wᵢ · (G(jointᵢ) · IBMᵢ) · p` and §3.7.2.2 morph targets `p = p₀ + Σₖ wₖ·δₖ`.
//!
//! Everything is precomputed at load time; [`GltfAnimation::evaluate`] writes straight into the
//! caller's buffer. Its only scratch (node matrices, morph weights, joint matrices) lives in a
//! `thread_local!` that grows once per thread and is then reused, so a frame allocates nothing.

use crate::scene::{Animation, MeshMotion, MotionKind};
use glam::{Mat4, Quat, Vec3, Vec3A};
use std::cell::RefCell;

/// Sampler interpolation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Interp {
    Step,
    Linear,
    Cubic,
}

/// The animated property of a channel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Prop {
    Translation,
    Rotation,
    Scale,
    Weights,
}

/// One animation channel with its sampler's data.
#[derive(Clone, Debug)]
pub(crate) struct Channel {
    pub node: u32,
    pub prop: Prop,
    pub interp: Interp,
    /// Key times, non-decreasing.
    pub times: Vec<f32>,
    /// Key values (`width` floats each; three per key for CUBICSPLINE: in-tangent, value,
    /// out-tangent).
    pub values: Vec<f32>,
    /// Floats per value: 3 (T, S), 4 (R), morph target count (weights).
    pub width: usize,
}

impl Channel {
    /// Writes the channel's value at `t` into `out` (`out.len() == width`). Clamped outside the
    /// key range; a non-finite `t` gives the first key.
    pub(crate) fn sample(&self, t: f32, out: &mut [f32]) {
        let w = self.width;
        let n = self.times.len();
        let stride = if self.interp == Interp::Cubic { 3 } else { 1 };
        let value = |k: usize| {
            let base = (k * stride + usize::from(stride == 3)) * w;
            &self.values[base..base + w]
        };
        let i = self.times.partition_point(|&k| k <= t);
        if i == 0 || n == 1 {
            out.copy_from_slice(value(0));
            return;
        }
        if i >= n {
            out.copy_from_slice(value(n - 1));
            return;
        }
        let (k0, k1) = (i - 1, i);
        let (t0, t1) = (self.times[k0], self.times[k1]);
        let dt = t1 - t0;
        let s = if dt > 0.0 {
            ((t - t0) / dt).clamp(0.0, 1.0)
        } else {
            0.0
        };
        match self.interp {
            Interp::Step => out.copy_from_slice(value(k0)),
            Interp::Linear => {
                let (a, b) = (value(k0), value(k1));
                if self.prop == Prop::Rotation {
                    let q = slerp_keys(
                        Quat::from_xyzw(a[0], a[1], a[2], a[3]),
                        Quat::from_xyzw(b[0], b[1], b[2], b[3]),
                        s,
                    );
                    out.copy_from_slice(&q.to_array());
                } else {
                    for ((o, &x), &y) in out.iter_mut().zip(a).zip(b) {
                        *o = x + (y - x) * s;
                    }
                }
            }
            Interp::Cubic => {
                let (s2, s3) = (s * s, s * s * s);
                let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
                let h10 = s3 - 2.0 * s2 + s;
                let h01 = -2.0 * s3 + 3.0 * s2;
                let h11 = s3 - s2;
                let p0 = &self.values[(k0 * 3 + 1) * w..(k0 * 3 + 2) * w];
                let b0 = &self.values[(k0 * 3 + 2) * w..(k0 * 3 + 3) * w];
                let a1 = &self.values[(k1 * 3) * w..(k1 * 3 + 1) * w];
                let p1 = &self.values[(k1 * 3 + 1) * w..(k1 * 3 + 2) * w];
                for j in 0..w {
                    out[j] = h00 * p0[j] + h10 * dt * b0[j] + h01 * p1[j] + h11 * dt * a1[j];
                }
                if self.prop == Prop::Rotation {
                    let q = Quat::from_xyzw(out[0], out[1], out[2], out[3]).normalize();
                    if q.is_finite() {
                        out.copy_from_slice(&q.to_array());
                    }
                }
            }
        }
    }
}

/// The glTF 2.0 spec's spherical linear interpolation of two rotation keys (Appendix C,
/// "Interpolation", `slerp(q_k, q_{k+1}, t)`), after normalising both keys: the spec requires unit
/// quaternions, exporters write keys that are only close to unit (rounded or quantised), and a
/// slerp of non-unit keys is neither a rotation nor the spec's curve. Shortest path (`q_b` negated
/// when `q_a · q_b < 0`); a key of zero length is used as is.
pub(crate) fn slerp_keys(qa: Quat, qb: Quat, s: f32) -> Quat {
    let unit = |q: Quat| {
        let n = q.length();
        if n > 0.0 && n.is_finite() {
            q / n
        } else {
            q
        }
    };
    unit(qa).slerp(unit(qb), s)
}

/// A node's rest transform.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Trs {
    pub t: Vec3,
    pub r: Quat,
    pub s: Vec3,
}

#[derive(Clone, Debug)]
pub(crate) struct Node {
    pub parent: Option<u32>,
    /// The rest transform as TRS (used when the node is animated).
    pub rest: Trs,
    /// The rest transform as a matrix (the file's matrix when it gave one).
    pub rest_matrix: Mat4,
    /// Channels `channels.start..channels.end` (sorted by node) animate this node.
    pub channels: std::ops::Range<u32>,
    /// Morph weights `weights.start..weights.end` of the scratch weight buffer belong to
    /// this node (its mesh's morph targets).
    pub weights: std::ops::Range<u32>,
}

/// Skinning data of one mesh instance: `k` influences per vertex.
#[derive(Clone, Debug)]
pub(crate) struct SkinBinding {
    /// Joint node of every joint slot.
    pub joint_nodes: Vec<u32>,
    pub inverse_bind: Vec<Mat4>,
    pub k: usize,
    /// Per vertex, `k` joint slots (`joint_nodes.len()` means "the mesh node itself", used for
    /// vertices whose weights are all zero).
    pub joints: Vec<u32>,
    /// Per vertex, `k` weights summing to 1.
    pub weights: Vec<f32>,
}

impl SkinBinding {
    /// The joint matrices `G(jointᵢ) · IBMᵢ` from the node matrices `world`, and the mesh
    /// node's own matrix `node_world` last, written into `scratch` (at least one longer than the
    /// joint count); returns them.
    pub(crate) fn joint_matrices<'s>(
        &self,
        world: &[Mat4],
        node_world: Mat4,
        scratch: &'s mut [Mat4],
    ) -> &'s [Mat4] {
        let nj = self.joint_nodes.len();
        let mats = &mut scratch[..nj + 1];
        for (j, (&jn, ibm)) in self.joint_nodes.iter().zip(&self.inverse_bind).enumerate() {
            mats[j] = world[jn as usize] * *ibm;
        }
        mats[nj] = node_world;
        mats
    }

    /// Vertex `v`'s skinning matrix `Σᵢ wᵢ · mats[jointᵢ]`.
    #[inline]
    pub(crate) fn blend(&self, mats: &[Mat4], v: usize) -> Mat4 {
        let js = &self.joints[v * self.k..(v + 1) * self.k];
        let ws = &self.weights[v * self.k..(v + 1) * self.k];
        let mut m = Mat4::ZERO;
        for (&j, &w) in js.iter().zip(ws) {
            if w != 0.0 {
                m += mats[j as usize] * w;
            }
        }
        m
    }
}

/// One drawn primitive: a node's instance of a mesh primitive.
#[derive(Clone, Debug)]
pub(crate) struct Instance {
    pub node: u32,
    pub first_vertex: u32,
    pub base: Vec<Vec3A>,
    /// Morph target position deltas, target-major (`targets × base.len()`).
    pub deltas: Vec<Vec3A>,
    pub targets: usize,
    pub skin: Option<SkinBinding>,
    /// The file's unit `NORMAL`s (empty: the renderer computes the mesh's normals).
    pub normals: Vec<Vec3A>,
    /// Morph target `NORMAL` deltas, target-major like `deltas` (empty when no target has any).
    pub normal_deltas: Vec<Vec3A>,
}

/// A glTF scene's animation (one clip), ready to evaluate.
#[derive(Clone, Debug)]
pub struct GltfAnimation {
    pub(crate) nodes: Vec<Node>,
    /// Node indices, parents before children.
    pub(crate) order: Vec<u32>,
    pub(crate) channels: Vec<Channel>,
    pub(crate) default_weights: Vec<f32>,
    pub(crate) instances: Vec<Instance>,
    pub(crate) vertex_count: usize,
    pub(crate) motion: MotionKind,
    /// Largest joint count + 1 over the instances (joint-matrix scratch size).
    pub(crate) max_joints: usize,
    /// Motion class and shape of every instance (one per scene mesh, same order).
    pub(crate) mesh_motion: Vec<MeshMotion>,
    /// Which instances have file normals; `None` when none has.
    pub(crate) normal_meshes: Option<Vec<bool>>,
}

#[derive(Default)]
pub(super) struct Scratch {
    pub(super) world: Vec<Mat4>,
    pub(super) weights: Vec<f32>,
    pub(super) joints: Vec<Mat4>,
    value: Vec<f32>,
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

impl GltfAnimation {
    /// World matrices of every node at `t` into `world`, morph weights into `weights`.
    fn evaluate_nodes(&self, t: f32, world: &mut [Mat4], weights: &mut [f32], val: &mut [f32]) {
        weights.copy_from_slice(&self.default_weights);
        for &n in &self.order {
            let node = &self.nodes[n as usize];
            let local = if node.channels.is_empty() {
                node.rest_matrix
            } else {
                let mut trs = node.rest;
                for ch in &self.channels[node.channels.start as usize..node.channels.end as usize] {
                    let v = &mut val[..ch.width];
                    ch.sample(t, v);
                    match ch.prop {
                        Prop::Translation => trs.t = Vec3::new(v[0], v[1], v[2]),
                        Prop::Scale => trs.s = Vec3::new(v[0], v[1], v[2]),
                        Prop::Rotation => {
                            trs.r = Quat::from_xyzw(v[0], v[1], v[2], v[3]).normalize()
                        }
                        Prop::Weights => {
                            let dst = &mut weights
                                [node.weights.start as usize..node.weights.end as usize];
                            if dst.len() == v.len() {
                                dst.copy_from_slice(v);
                            }
                        }
                    }
                }
                Mat4::from_scale_rotation_translation(trs.s, trs.r, trs.t)
            };
            world[n as usize] = match node.parent {
                Some(p) => world[p as usize] * local,
                None => local,
            };
        }
    }

    /// World matrix of node `n` at `t` (allocates; for cameras at load time).
    pub(crate) fn node_world(&self, t: f32, n: u32) -> Mat4 {
        let mut world = vec![Mat4::IDENTITY; self.nodes.len()];
        let mut weights = self.default_weights.clone();
        let mut val = vec![0.0; self.max_width()];
        self.evaluate_nodes(t, &mut world, &mut weights, &mut val);
        world.get(n as usize).copied().unwrap_or(Mat4::IDENTITY)
    }

    /// True when node `n` or one of its ancestors is animated.
    pub(crate) fn node_animated(&self, n: u32) -> bool {
        super::nodes::node_moves(&self.nodes, n)
    }

    fn max_width(&self) -> usize {
        self.channels.iter().map(|c| c.width).max().unwrap_or(0)
    }

    /// Sizes the scratch for this animation and evaluates every node's matrix and the morph
    /// weights at `t` into it.
    pub(super) fn nodes_at(&self, t: f32, s: &mut Scratch) {
        s.world.resize(self.nodes.len(), Mat4::IDENTITY);
        s.weights.resize(self.default_weights.len(), 0.0);
        s.value.resize(self.max_width(), 0.0);
        s.joints.resize(self.max_joints, Mat4::IDENTITY);
        self.evaluate_nodes(t, &mut s.world, &mut s.weights, &mut s.value);
    }

    /// Runs `f` with this thread's scratch (a fresh one if an evaluation re-entered itself).
    pub(super) fn with_scratch(&self, f: impl FnOnce(&mut Scratch)) {
        SCRATCH.with(|cell| match cell.try_borrow_mut() {
            Ok(mut s) => f(&mut s),
            Err(_) => f(&mut Scratch::default()),
        });
    }

    fn evaluate_with(&self, t: f32, out: &mut [Vec3A], s: &mut Scratch) {
        self.nodes_at(t, s);
        for inst in &self.instances {
            let n = inst.base.len();
            let first = inst.first_vertex as usize;
            let Some(dst) = out.get_mut(first..first + n) else {
                continue;
            };
            dst.copy_from_slice(&inst.base);
            let node = &self.nodes[inst.node as usize];
            if inst.targets > 0 {
                let w = &s.weights[node.weights.start as usize..node.weights.end as usize];
                add_morph_deltas(dst, &inst.deltas, w, inst.targets);
            }
            let node_world = s.world[inst.node as usize];
            match &inst.skin {
                None => {
                    for p in dst.iter_mut() {
                        *p = node_world.transform_point3a(*p);
                    }
                }
                Some(sk) => {
                    let mats = sk.joint_matrices(&s.world, node_world, &mut s.joints);
                    for (v, p) in dst.iter_mut().enumerate() {
                        *p = sk.blend(mats, v).transform_point3a(*p);
                    }
                }
            }
        }
    }
}

impl Animation for GltfAnimation {
    fn vertex_count(&self) -> usize {
        self.vertex_count
    }

    fn evaluate(&self, t: f32, out: &mut [Vec3A]) {
        self.with_scratch(|s| self.evaluate_with(t, out, s));
    }

    fn normal_meshes(&self) -> Option<&[bool]> {
        self.normal_meshes.as_deref()
    }

    fn evaluate_normals(&self, t: f32, out: &mut [Vec3A]) {
        if self.normal_meshes.is_some() {
            self.with_scratch(|s| {
                self.nodes_at(t, s);
                super::normals::write_normals(&self.instances, &self.nodes, s, out);
            });
        }
    }

    fn motion(&self) -> MotionKind {
        self.motion
    }

    fn mesh_motion(&self) -> Option<&[MeshMotion]> {
        Some(&self.mesh_motion)
    }

    fn object_positions(&self, mesh: usize) -> Option<&[Vec3A]> {
        let inst = self.instances.get(mesh)?;
        let kind = self.mesh_motion.get(mesh)?.kind;
        // Static morph weights would displace the base positions: only plain meshes qualify.
        (matches!(kind, MotionKind::Static | MotionKind::Rigid)
            && inst.targets == 0
            && inst.skin.is_none())
        .then_some(&inst.base[..])
    }

    fn mesh_transforms(&self, t: f32, out: &mut [Mat4]) -> bool {
        self.with_scratch(|s| {
            self.nodes_at(t, s);
            for (o, inst) in out.iter_mut().zip(&self.instances) {
                *o = s.world[inst.node as usize];
            }
        });
        true
    }
}

/// Adds the first `targets` morph targets' `deltas` (target `k`'s at `k·n..(k+1)·n`, `n` =
/// `dst.len()`) times their `weights` to `dst`: `p = base + Σₖ wₖ·Δₖ` (glTF 2.0, "Morph
/// Targets"); a target whose weight is 0 or whose deltas are missing is skipped.
pub(super) fn add_morph_deltas(
    dst: &mut [Vec3A],
    deltas: &[Vec3A],
    weights: &[f32],
    targets: usize,
) {
    let n = dst.len();
    for (k, &wk) in weights.iter().enumerate().take(targets) {
        if wk == 0.0 {
            continue;
        }
        if let Some(d) = deltas.get(k * n..(k + 1) * n) {
            for (p, &dp) in dst.iter_mut().zip(d) {
                *p += dp * wk;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ch(interp: Interp, prop: Prop, times: &[f32], values: &[f32], width: usize) -> Channel {
        Channel {
            node: 0,
            prop,
            interp,
            times: times.to_vec(),
            values: values.to_vec(),
            width,
        }
    }

    #[test]
    fn samplers_interpolate_and_clamp() {
        let c = ch(Interp::Linear, Prop::Weights, &[1.0, 3.0], &[0.0, 4.0], 1);
        let mut o = [0.0];
        for (t, want) in [(0.0, 0.0), (1.0, 0.0), (2.0, 2.0), (3.0, 4.0), (9.0, 4.0)] {
            c.sample(t, &mut o);
            assert_eq!(o[0], want, "t={t}");
        }
        c.sample(f32::NAN, &mut o);
        assert_eq!(o[0], 0.0);
        let c = ch(Interp::Step, Prop::Weights, &[1.0, 3.0], &[5.0, 4.0], 1);
        c.sample(2.9, &mut o);
        assert_eq!(o[0], 5.0);
        c.sample(3.0, &mut o);
        assert_eq!(o[0], 4.0);
        // Cubic: in, value, out per key; zero tangents give smoothstep.
        let c = ch(
            Interp::Cubic,
            Prop::Weights,
            &[0.0, 2.0],
            &[9.0, 0.0, 0.0, 0.0, 1.0, 9.0],
            1,
        );
        c.sample(1.0, &mut o);
        assert!((o[0] - 0.5).abs() < 1e-6);
        c.sample(0.5, &mut o);
        assert!((o[0] - (3.0 * 0.0625 - 2.0 * 0.015625)).abs() < 1e-6);
        // Cubic with unit tangents on a line reproduces the line.
        let c = ch(
            Interp::Cubic,
            Prop::Weights,
            &[0.0, 2.0],
            &[1.0, 0.0, 1.0, 1.0, 2.0, 1.0],
            1,
        );
        c.sample(0.5, &mut o);
        assert!((o[0] - 0.5).abs() < 1e-6, "{}", o[0]);
    }

    /// The spec's formula, in f64: `a·sin(θ(1 − s))/sin θ + b·sin(θs)/sin θ`, `cos θ = a·b`,
    /// for unit keys (shortest path).
    fn spec_slerp(a: [f64; 4], b: [f64; 4], s: f64) -> [f64; 4] {
        let n = |q: [f64; 4]| {
            let l = q.iter().map(|x| x * x).sum::<f64>().sqrt();
            q.map(|x| x / l)
        };
        let (a, mut b) = (n(a), n(b));
        let mut d: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
        if d < 0.0 {
            b = b.map(|x| -x);
            d = -d;
        }
        let th = d.min(1.0).acos();
        let (wa, wb) = ((th * (1.0 - s)).sin() / th.sin(), (th * s).sin() / th.sin());
        std::array::from_fn(|i| wa * a[i] + wb * b[i])
    }

    #[test]
    fn rotation_keys_are_normalised_before_slerp_as_the_spec_requires() {
        // Keys 133.2° apart about Z, written with lengths 0.9 and 1.15 (as a quantising exporter
        // may): the sample must be the spec's slerp of the unit keys.
        let qa = Quat::from_rotation_z(0.3);
        let qb = Quat::from_rotation_z(0.3 + 133.2f32.to_radians());
        let (la, lb) = (0.9f32, 1.15f32);
        let c = ch(
            Interp::Linear,
            Prop::Rotation,
            &[0.0, 1.0],
            &[
                qa.x * la,
                qa.y * la,
                qa.z * la,
                qa.w * la,
                qb.x * lb,
                qb.y * lb,
                qb.z * lb,
                qb.w * lb,
            ],
            4,
        );
        let mut o = [0.0; 4];
        let f = |q: Quat| q.to_array().map(f64::from);
        for s in [0.1f32, 0.37, 0.5, 0.9] {
            c.sample(s, &mut o);
            let want = spec_slerp(f(qa), f(qb), s as f64);
            for i in 0..4 {
                assert!(
                    (o[i] as f64 - want[i]).abs() < 1e-6,
                    "s={s}: {o:?} vs {want:?}"
                );
            }
        }
    }

    #[test]
    fn rotation_uses_slerp() {
        let q1 = Quat::from_rotation_z(std::f32::consts::FRAC_PI_2);
        let c = ch(
            Interp::Linear,
            Prop::Rotation,
            &[0.0, 1.0],
            &[0.0, 0.0, 0.0, 1.0, q1.x, q1.y, q1.z, q1.w],
            4,
        );
        let mut o = [0.0; 4];
        c.sample(0.5, &mut o);
        let q = Quat::from_array(o);
        let want = Quat::from_rotation_z(std::f32::consts::FRAC_PI_4);
        assert!(q.angle_between(want) < 1e-5);
    }
}
