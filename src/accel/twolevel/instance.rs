//! Rigid instances of a two-level scene: one object-space BVH per shape, built once and shared
//! by every instance drawing that shape (CesiumMilkTruck's two wheel nodes), placed in the
//! world per frame by the instance's transform only; the top level is the list of instance
//! boxes, recomputed per frame from each shape's root box and transform (a few dozen boxes:
//! culled four at a time per packet of a tile by the packet's interval bounds, then per 16-ray
//! chunk, or per ray).
//!
//! Exactness (`docs/instances.md`): the object-space tree only culls. A ray is transformed into
//! object space, `o' = L⁻¹(o − t)` (f64, rounded to f32, once per origin), `d' = L⁻¹d` (in f32
//! from the rows of `L⁻¹` rounded to f32, `simd::transform_dir`; the ray parameter is unchanged
//! by an affine map), and meets the node boxes widened by a margin `m` that covers (1) the
//! rounding of the posed vertices `P = fl(L p + t)` (`E = γ₄(‖L‖∞ R + ‖t‖∞)`), (2) the kernel's
//! slack around a world triangle (`η = 64u(‖o‖∞ + R_w)`), both mapped by `‖L⁻¹‖∞`, (3) the f32
//! direction product (`γ₅‖L⁻¹‖∞(‖o‖∞ + R_w + η)`), (4) the f32 rounding of the object origin,
//! of the widened box and of the slab distances; the leaves' triangles are then tested **in
//! world space**, with the caller's ray and the frame's posed vertices, by the kernel every flat
//! structure uses, so the hits are bit for bit the flat structures'. An object-space triangle
//! test would be a different f32 computation (other vertices, another ray), deciding edge rays
//! and ties differently. Transforms with `‖L‖∞‖L⁻¹‖∞ > 10⁶` (a scale animated to zero) are
//! traced by testing the instance's world triangles one by one.

use crate::accel::bvh::{
    placed_stack, BoxGroups, PlacedOrigin, PlacedRay, PlacedStack, TilePacket,
};
use crate::accel::{Bvh, Counters, TileRays};
use crate::error::{Error, Result};
use crate::geom::is_degenerate;
use crate::geom::watertight::{intersect_f32, RayPre};
use crate::math::{Aabb, Hit, Ray, ENTRY_PAD};
use crate::scene::hit_filter::accept_hit;
use crate::scene::{Animation, Frame, MeshRange, Scene};
use crate::simd::transform_dir;
use glam::{DMat3, DVec3, Mat4, Vec3A};
use std::sync::Arc;

/// f32 unit roundoff.
const U: f64 = f32::EPSILON as f64 * 0.5;
/// Largest `‖L‖∞‖L⁻¹‖∞` traced through the object-space tree.
const MAX_CONDITION: f64 = 1e6;

/// One shape's object-space tree.
struct Shape {
    bvh: Bvh,
    /// Box of the object-space vertices.
    root: Aabb,
    /// Largest object-space coordinate magnitude `R`.
    radius: f64,
    /// The object-space vertices and triangles (instances of a shape draw exactly these).
    object: Vec<Vec3A>,
    tris: Vec<[u32; 3]>,
}

/// One instance: a scene mesh drawing a shape.
#[derive(Clone, Copy, Debug)]
struct Inst {
    mesh: u32,
    shape: u32,
    first_tri: u32,
    tris: u32,
    first_vert: u32,
}

/// An instance's placement in the current frame.
#[derive(Clone, Copy, Debug, Default)]
struct Place {
    inv: DMat3,
    /// The rows of `inv` rounded to f32 (directions are mapped in f32, `transform_dir`).
    rows: [[f32; 3]; 3],
    t: DVec3,
    /// `‖L⁻¹‖∞`.
    inv_norm: f64,
    /// Rounding bound of the posed vertices, `E`.
    e: f64,
    /// Bound on the posed coordinates' magnitude, `R_w`.
    r_world: f64,
    /// World box of the shape's root box under the transform, widened by `E`.
    world: Aabb,
    /// Ill-conditioned: world triangles tested one by one.
    brute: bool,
}

/// The rigid instances of a scene (see the module docs).
pub(crate) struct Instances {
    shapes: Vec<Shape>,
    insts: Vec<Inst>,
    places: Vec<Place>,
    mats: Vec<Mat4>,
    anim: Arc<dyn Animation>,
}

/// Meshes of `scene` that can be instances: their object-space vertices and per-mesh transforms
/// are known and their triangles index only their own vertices.
pub(crate) fn instanceable(scene: &Scene, m: usize) -> bool {
    let mut mats = vec![Mat4::IDENTITY; scene.meshes().len()];
    scene
        .animation()
        .mesh_transforms(scene.time_range().0, &mut mats)
        && local_tris(scene, m).is_some()
}

/// The triangles of mesh `m` on its object-space vertices, if it has them.
fn local_tris(scene: &Scene, m: usize) -> Option<Vec<[u32; 3]>> {
    let mesh = scene.meshes().get(m)?;
    let obj = scene.animation().object_positions(m)?;
    let (v0, nv) = (mesh.verts.start, mesh.verts.end - mesh.verts.start);
    if obj.len() != nv as usize {
        return None;
    }
    mesh.tris
        .clone()
        .map(|t| {
            let tri = scene.triangles().get(t as usize)?;
            let l = tri.map(|v| v.wrapping_sub(v0));
            l.iter().all(|&v| v < nv).then_some(l)
        })
        .collect()
}

impl Instances {
    /// The instances of `meshes` (all [`instanceable`]), one tree per distinct shape.
    pub(super) fn build(scene: &Scene, meshes: &[usize]) -> Result<Instances> {
        let mut shapes: Vec<Shape> = Vec::new();
        let mut keys: Vec<(u32, usize)> = Vec::new();
        let mut insts = Vec::new();
        for &m in meshes {
            let bad = || Error::arg("accel", format!("mesh {m} cannot be instanced"));
            let tris = local_tris(scene, m).ok_or_else(bad)?;
            let obj = scene.animation().object_positions(m).ok_or_else(bad)?;
            let key = scene.mesh_motion(m).shape;
            // Instances of one shape share a tree when they draw the same vertices and triangles.
            let found = keys
                .iter()
                .find(|&&(k, i)| {
                    k == key && shapes[i].object[..] == obj[..] && shapes[i].tris == tris
                })
                .map(|&(_, i)| i);
            let shape = match found {
                Some(i) => i,
                None => {
                    shapes.push(Shape::build(obj, tris, m as u32)?);
                    keys.push((key, shapes.len() - 1));
                    shapes.len() - 1
                }
            };
            let mesh = &scene.meshes()[m];
            insts.push(Inst {
                mesh: m as u32,
                shape: shape as u32,
                first_tri: mesh.tris.start,
                tris: mesh.tris.end - mesh.tris.start,
                first_vert: mesh.verts.start,
            });
        }
        Ok(Instances {
            places: vec![Place::default(); insts.len()],
            shapes,
            insts,
            mats: vec![Mat4::IDENTITY; scene.meshes().len()],
            anim: scene.animation().clone(),
        })
    }

    /// Shapes (object-space trees) held.
    pub(super) fn shape_count(&self) -> usize {
        self.shapes.len()
    }

    /// Instances held.
    pub(super) fn instance_count(&self) -> usize {
        self.insts.len()
    }

    /// Places every instance for `frame` (which must be the scene's evaluation at `frame.time`:
    /// checked on each instance's first vertex).
    pub(super) fn update(&mut self, frame: &Frame) -> Result<()> {
        if !self.anim.mesh_transforms(frame.time(), &mut self.mats) {
            return Err(Error::arg(
                "accel",
                "the animation lost its mesh transforms",
            ));
        }
        for (inst, place) in self.insts.iter().zip(self.places.iter_mut()) {
            let shape = &self.shapes[inst.shape as usize];
            let m = self.mats[inst.mesh as usize];
            let first = frame.positions().get(inst.first_vert as usize).copied();
            if let (Some(&p), Some(w)) = (shape.object.first(), first) {
                let placed = m.transform_point3a(p);
                if placed != w && !(placed.is_nan() && w.is_nan()) {
                    return Err(Error::arg(
                        "frame",
                        format!(
                            "mesh {}: the frame is not the scene evaluated at t = {}",
                            inst.mesh,
                            frame.time()
                        ),
                    ));
                }
            }
            *place = Place::new(&m, shape, frame, inst);
        }
        Ok(())
    }

    /// Merges into `best` the closest hit of `ray` among the instances.
    pub(super) fn intersect(
        &self,
        frame: &Frame,
        ray: &Ray,
        best: &mut Option<Hit>,
        s: &mut Counters,
    ) {
        if !ray.is_valid() {
            return;
        }
        let mut pre = RayPre::new(ray);
        let mut stack = placed_stack();
        for i in 0..self.insts.len() {
            let o = self.block_origin(i, ray.origin);
            self.trace_ray(frame, i, &o, (ray, &mut pre), best, &mut stack, s);
        }
    }

    /// Sets `origins` to what the origin `origin` of a tile makes of each instance, and
    /// `groups` to their widened world boxes, for [`Instances::trace_packet`].
    pub(super) fn prepare(
        &self,
        origin: Vec3A,
        origins: &mut Vec<BlockOrigin>,
        groups: &mut BoxGroups,
    ) {
        origins.clear();
        origins.extend((0..self.insts.len()).map(|i| self.block_origin(i, origin)));
        groups.set(origin, origins.iter().map(|o| o.world));
    }

    /// Merges into packet `pk` (rays of `tile`) the closest hits among the instances, by its
    /// 16-ray chunks (`bvh/placed_packet.rs`): instances culled four at a time by the packet's
    /// bounds, then per chunk by their widened world boxes, each survivor traced through its
    /// object-space tree by the chunks that meet it; ill-conditioned instances, and lanes whose
    /// object-space direction is not valid, ray by ray. `origins` and `groups` are
    /// [`Instances::prepare`]'s for the tile's origin.
    pub(super) fn trace_packet(
        &self,
        frame: &Frame,
        tile: &TileRays,
        pk: &mut TilePacket,
        (origins, groups): (&[BlockOrigin], &BoxGroups),
        s: &mut Counters,
    ) {
        for g in 0..groups.len() {
            let mut met = pk.cull(groups, g);
            while met != 0 {
                let i = 4 * g + met.trailing_zeros() as usize;
                met &= met - 1;
                let (Some(o), Some(inst), Some(p)) =
                    (origins.get(i), self.insts.get(i), self.places.get(i))
                else {
                    continue;
                };
                let lanes = pk.world_lanes(&o.world);
                if lanes.iter().all(|&m| m == 0) {
                    continue;
                }
                let left = if p.brute {
                    lanes
                } else {
                    let place = PlacedOrigin {
                        origin: Vec3A::from(o.origin),
                        rows: p.rows,
                        margin: o.margin,
                    };
                    let bvh = &self.shapes[inst.shape as usize].bvh;
                    bvh.trace_placed(pk, frame, inst.first_tri, &place, &lanes, s)
                };
                if left.iter().any(|&m| m != 0) {
                    let mut stack = placed_stack();
                    pk.each_lane(&left, |k, best| {
                        let ray = tile.ray(k);
                        let mut pre = RayPre::new(&ray);
                        self.trace_ray(frame, i, o, (&ray, &mut pre), best, &mut stack, s);
                    });
                }
            }
        }
    }

    /// What a shared origin makes of instance `i`: its object-space origin, the box margin and
    /// the world box widened by the kernel's slack.
    fn block_origin(&self, i: usize, origin: Vec3A) -> BlockOrigin {
        let p = &self.places[i];
        let r = self.shapes[self.insts[i].shape as usize].radius;
        let o = origin.as_dvec3();
        let eta = 64.0 * U * (o.abs().max_element() + p.r_world);
        let oo = p.inv * (o - p.t);
        // The f32 product `d' = L⁻¹d` (`transform_dir`): `γ₅‖L⁻¹‖‖s·d‖` at the hit's `s`.
        let dir = gamma(5) * (o.abs().max_element() + p.r_world + eta);
        let m1 = p.inv_norm * (p.e + eta + dir);
        let margin = 2.0 * (m1 + 8.0 * U * (oo.abs().max_element() + r + m1));
        BlockOrigin {
            origin: oo.as_vec3().to_array(),
            margin: round_up(margin),
            world: widen(p.world, eta),
        }
    }

    /// Merges into `best` the closest hit of `ray` (prepared as `pre`) in instance `i`.
    #[allow(clippy::too_many_arguments)]
    fn trace_ray(
        &self,
        frame: &Frame,
        i: usize,
        o: &BlockOrigin,
        (ray, pre): (&Ray, &mut RayPre),
        best: &mut Option<Hit>,
        stack: &mut PlacedStack,
        s: &mut Counters,
    ) {
        // The closest hit so far prunes the instance only beyond the entry pad (`docs/bvh.md`).
        let t_max = best.map_or(ray.t_max, |h| h.t.min(ray.t_max)) * ENTRY_PAD;
        if o.world
            .intersect_ray(&ray.with_range(ray.t_min, t_max))
            .is_none()
        {
            return;
        }
        let (inst, p) = (&self.insts[i], &self.places[i]);
        if p.brute {
            brute(frame, inst, pre, ray, best);
            return;
        }
        let d = transform_dir(&p.rows, ray.dir.to_array());
        let obj = PlacedRay::new(o.origin, d, ray.t_min, o.margin);
        let shape = &self.shapes[inst.shape as usize];
        shape.bvh.intersect_placed(
            frame,
            (inst.first_tri, inst.mesh),
            &obj,
            ray,
            pre,
            best,
            stack,
            s,
        );
    }
}

/// An instance seen from one ray origin.
#[derive(Clone, Copy, Debug)]
pub(crate) struct BlockOrigin {
    origin: [f32; 3],
    margin: f32,
    world: Aabb,
}

impl Shape {
    /// The tree over object-space vertices `obj` and triangles `tris` of mesh `mesh`.
    fn build(obj: &[Vec3A], tris: Vec<[u32; 3]>, mesh: u32) -> Result<Shape> {
        let ranges = vec![MeshRange { first_tri: 0, mesh }];
        let frame = Frame::new(0.0, obj.to_vec(), tris.clone().into(), ranges.into())?;
        let mut bvh = Bvh::default();
        bvh.build(&frame);
        let fin = obj.iter().filter(|p| p.is_finite());
        let root = Aabb::from_points(fin.clone().copied());
        let radius = fin
            .map(|p| p.abs().max_element() as f64)
            .fold(0.0, f64::max);
        Ok(Shape {
            bvh,
            root,
            radius,
            object: obj.to_vec(),
            tris,
        })
    }
}

impl Place {
    /// The placement of `inst` (of `shape`) by the transform `m` in `frame`.
    fn new(m: &Mat4, shape: &Shape, frame: &Frame, inst: &Inst) -> Place {
        let l = DMat3::from_cols(
            m.x_axis.truncate().as_dvec3(),
            m.y_axis.truncate().as_dvec3(),
            m.z_axis.truncate().as_dvec3(),
        );
        let t = m.w_axis.truncate().as_dvec3();
        let inv = l.inverse();
        let norm = |a: &DMat3| {
            let r = a.transpose();
            [r.x_axis, r.y_axis, r.z_axis]
                .map(|row| row.abs().element_sum())
                .into_iter()
                .fold(0.0, f64::max)
        };
        let (ln, inv_norm) = (norm(&l), norm(&inv));
        let e = gamma(4) * (ln * shape.radius + t.abs().max_element());
        let r_world = ln * shape.radius + t.abs().max_element() + e;
        let ok = inv_norm.is_finite() && ln * inv_norm <= MAX_CONDITION && shape.root.is_valid();
        let world = if ok {
            widen(transform_box(&l, t, &shape.root), e)
        } else {
            world_bounds(frame, inst)
        };
        let rows =
            [0, 1, 2].map(|r| [inv.x_axis[r], inv.y_axis[r], inv.z_axis[r]].map(|x| x as f32));
        Place {
            inv,
            rows,
            t,
            inv_norm,
            e,
            r_world,
            world,
            brute: !ok,
        }
    }
}

/// `γ_n = n·u / (1 − n·u)` for f32.
fn gamma(n: u32) -> f64 {
    n as f64 * U / (1.0 - n as f64 * U)
}

/// The world box of object box `b` under `x ↦ l·x + t` (f64, then widened to cover the f64
/// rounding and rounded outward to f32).
fn transform_box(l: &DMat3, t: DVec3, b: &Aabb) -> Aabb {
    let c = (b.min.as_dvec3() + b.max.as_dvec3()) * 0.5;
    let h = (b.max.as_dvec3() - b.min.as_dvec3()) * 0.5;
    let abs = DMat3::from_cols(l.x_axis.abs(), l.y_axis.abs(), l.z_axis.abs());
    let wc = *l * c + t;
    let wh = abs * h + (wc.abs() + abs * c.abs() + h) * 1e-12;
    Aabb::new(down(wc - wh), up(wc + wh))
}

/// `b` widened by `m` on every side, rounded outward.
fn widen(b: Aabb, m: f64) -> Aabb {
    Aabb::new(
        down(b.min.as_dvec3() - DVec3::splat(m)),
        up(b.max.as_dvec3() + DVec3::splat(m)),
    )
}

fn down(v: DVec3) -> Vec3A {
    Vec3A::from(v.to_array().map(|x| (x as f32).next_down()))
}

fn up(v: DVec3) -> Vec3A {
    Vec3A::from(v.to_array().map(|x| (x as f32).next_up()))
}

fn round_up(x: f64) -> f32 {
    (x as f32).next_up()
}

/// Box of the instance's posed vertices in `frame` (finite ones).
fn world_bounds(frame: &Frame, inst: &Inst) -> Aabb {
    (inst.first_tri..inst.first_tri + inst.tris)
        .filter_map(|t| frame.tri_bounds(t))
        .fold(Aabb::EMPTY, Aabb::union)
}

/// Merges into `best` the closest hit of `ray` among the instance's world triangles.
fn brute(frame: &Frame, inst: &Inst, pre: &mut RayPre, ray: &Ray, best: &mut Option<Hit>) {
    for id in inst.first_tri..inst.first_tri + inst.tris {
        let [a, b, c] = frame.tri(id);
        pre.t_max = best.map_or(ray.t_max, |h| h.t.min(ray.t_max));
        let h = intersect_f32(pre, a, b, c).filter(|_| !is_degenerate(a, b, c));
        if let Some(h) = h.filter(|_| accept_hit(frame, id, [a, b, c], ray.origin, ray.dir)) {
            let cand = h.hit(id, inst.mesh);
            if best.is_none_or(|b| cand.closer_than(&b)) {
                *best = Some(cand);
            }
        }
    }
}
