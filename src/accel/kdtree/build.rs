//! SAH kd-tree construction in O(N log N) (Wald & Havran, "On building fast kd-trees for ray
//! tracing, and on doing that in O(N log N)", IEEE RT 2006; docs/algorithms.md §6).
//!
//! Cost of splitting voxel `V` at plane `p` into `V_L`, `V_R` with `N_L`, `N_R` primitives on
//! either side and `N_P` lying in the plane:
//!
//! `C(p) = λ(p) · [K_T + K_I · (SA(V_L)/SA(V) · (N_L + N_P) + SA(V_R)/SA(V) · N_R)]`
//! (or with `N_P` on the right, whichever is cheaper), `λ = 0.8` when one side is empty;
//! a leaf is made when `min_p C(p) >= K_I · N` or at the depth limit `8 + 1.3·log2 N`.
//!
//! Candidates are the bounds of each primitive **clipped to the voxel** ("perfect splits":
//! triangles are clipped by Sutherland–Hodgman in f64 and rounded outwards, `crate::geom::clip`). One event list per
//! axis is sorted once at the root with the order `end < planar < start` at equal positions;
//! after a split the lists of one-sided primitives are filtered into the children (keeping the
//! order), and only the straddling primitives are re-clipped, their events sorted and merged.
//! That is O(N) per level and O(N log N) in total.
//!
//! The builder is generic over what it stores ([`KdPrimitives`]): triangles of a
//! [`Frame`] ([`TrianglePrims`]) or axis-aligned boxes ([`BoxPrims`], e.g. the space-time boxes of
//! a fuzzy kd-tree). Building over boxes:
//!
//! ```
//! use dynray::{BoxPrims, KdParams, KdTree};
//! use dynray::Aabb;
//! use dynray::glam::Vec3A;
//!
//! let boxes: Vec<Aabb> = (0..100)
//!     .map(|i| {
//!         let p = Vec3A::new(i as f32, (i % 7) as f32, 0.0);
//!         Aabb::new(p, p + Vec3A::splat(0.5))
//!     })
//!     .collect();
//! let mut tree = KdTree::new();
//! tree.rebuild(&BoxPrims(&boxes), &KdParams::default())?;
//! tree.validate(&BoxPrims(&boxes))?;
//! assert!(tree.nodes().len() > 1);
//! # Ok::<(), dynray::Error>(())
//! ```

use super::node::{split_voxel, KdNode, KdTree, MAX_NODE_FIELD};
use crate::error::{Error, Result};
use crate::geom::clip::clip_triangle;
use crate::math::Aabb;
use crate::scene::Frame;

/// What a kd-tree stores: `len()` primitives with bounds, clippable to a voxel.
pub trait KdPrimitives: Sync {
    /// Number of primitives (indices `0..len`).
    fn len(&self) -> usize;
    /// True when there is no primitive.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Bounds of primitive `i`; `None` leaves it out of the tree (e.g. a non-finite vertex).
    fn bounds(&self, i: u32) -> Option<Aabb>;
    /// Conservative bounds of the part of primitive `i` inside the closed `voxel`; `None` when
    /// it does not meet the voxel. Must lie within `voxel` and within [`KdPrimitives::bounds`].
    fn clip(&self, i: u32, voxel: &Aabb) -> Option<Aabb>;
}

/// The triangles of a frame, clipped exactly to voxels (perfect splits).
#[derive(Clone, Copy, Debug)]
pub struct TrianglePrims<'a>(pub &'a Frame);

/// Triangles of a frame with their boxes clipped to voxels (`box ∩ voxel`): cheaper to build,
/// looser leaves (the [`KdParams::fast`] preset).
#[derive(Clone, Copy, Debug)]
pub struct TriangleBoxPrims<'a>(pub &'a Frame);

/// Axis-aligned boxes as primitives (`clip = box ∩ voxel`).
#[derive(Clone, Copy, Debug)]
pub struct BoxPrims<'a>(pub &'a [Aabb]);

/// The box of triangle `i` of `frame`, or `None` for a degenerate one (collinear or non-finite,
/// [`crate::geom::is_degenerate`]): the reference never hits those, the f32 kernel's rounded
/// shear can, so the tree leaves them out.
#[inline]
fn live_bounds(frame: &Frame, i: u32) -> Option<Aabb> {
    let [a, b, c] = frame.tri(i);
    if crate::geom::is_degenerate(a, b, c) {
        return None;
    }
    frame.tri_bounds(i)
}

impl KdPrimitives for TrianglePrims<'_> {
    fn len(&self) -> usize {
        self.0.len()
    }
    #[inline]
    fn bounds(&self, i: u32) -> Option<Aabb> {
        live_bounds(self.0, i)
    }
    fn clip(&self, i: u32, voxel: &Aabb) -> Option<Aabb> {
        let b = self.0.tri_bounds(i)?;
        if voxel.contains_box(&b) {
            return Some(b);
        }
        clip_triangle(self.0.tri(i), voxel)
    }
}

impl KdPrimitives for TriangleBoxPrims<'_> {
    fn len(&self) -> usize {
        self.0.len()
    }
    #[inline]
    fn bounds(&self, i: u32) -> Option<Aabb> {
        live_bounds(self.0, i)
    }
    fn clip(&self, i: u32, voxel: &Aabb) -> Option<Aabb> {
        let b = self.0.tri_bounds(i)?.intersection(*voxel);
        b.is_valid().then_some(b)
    }
}

impl KdPrimitives for BoxPrims<'_> {
    fn len(&self) -> usize {
        self.0.len()
    }
    #[inline]
    fn bounds(&self, i: u32) -> Option<Aabb> {
        let b = *self.0.get(i as usize)?;
        (b.is_finite() && b.is_valid()).then_some(b)
    }
    fn clip(&self, i: u32, voxel: &Aabb) -> Option<Aabb> {
        let b = self.bounds(i)?.intersection(*voxel);
        b.is_valid().then_some(b)
    }
}

/// SAH constants and limits of the builder.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KdParams {
    /// Cost of one traversal step (`K_T`).
    pub k_t: f32,
    /// Cost of one primitive intersection (`K_I`).
    pub k_i: f32,
    /// Cost factor `λ` when one side of a split is empty (0.8 = a 20% bonus).
    pub empty_bonus: f32,
    /// Depth limit = `depth_base + depth_slope · log2 N`, capped at `MAX_DEPTH`.
    pub depth_base: f32,
    /// Depth limit per doubling of the primitive count: `max_depth = depth_base + depth_slope·log2 N`.
    pub depth_slope: f32,
    /// Subtrees with at least this many primitives are built in parallel (feature `parallel`).
    pub parallel_min: usize,
}

/// Hard cap of the tree depth (the traversal stacks are this deep).
pub(crate) const MAX_DEPTH: u32 = 48;

impl Default for KdParams {
    /// Wald & Havran 2006: `K_T = 15`, `K_I = 20`, `λ = 0.8`, depth `8 + 1.3·log2 N`.
    fn default() -> Self {
        Self {
            k_t: 15.0,
            k_i: 20.0,
            empty_bonus: 0.8,
            depth_base: 8.0,
            depth_slope: 1.3,
            parallel_min: 8192,
        }
    }
}

impl KdParams {
    /// The paper's constants (same as `default()`).
    pub fn wald_havran() -> Self {
        Self::default()
    }
    /// For per-frame rebuilds: the paper's constants with a shallower depth limit
    /// (`8 + 1.0·log2 N`, the default's `1.3` slope lets the tree split to the limit with many
    /// duplicated references). Measured on twister 100K (1024², 2 threads): 646K → 173K nodes,
    /// 4.2 → 2.6 references per triangle, build instructions −47% (30K, callgrind), ray–triangle
    /// tests per primary ray 1.6 → 4.4 with frustum trace time unchanged (16-ray leaf tests).
    /// Use it with [`TriangleBoxPrims`] to skip triangle clipping as well.
    pub fn fast() -> Self {
        Self {
            depth_base: 8.0,
            depth_slope: 1.0,
            ..Self::default()
        }
    }
    /// The depth limit for `n` primitives.
    pub fn max_depth(&self, n: usize) -> u32 {
        let d = self.depth_base + self.depth_slope * (n.max(1) as f32).log2();
        if d.is_finite() {
            (d.max(0.0) as u32).min(MAX_DEPTH)
        } else {
            MAX_DEPTH
        }
    }
    fn check(&self) -> Result<()> {
        let ok = |x: f32| x.is_finite() && x >= 0.0;
        if !(ok(self.k_t)
            && ok(self.k_i)
            && self.k_i > 0.0
            && ok(self.empty_bonus)
            && ok(self.depth_base)
            && ok(self.depth_slope))
        {
            return Err(Error::arg(
                "kd-params",
                format!("SAH constants must be finite and non-negative (K_I > 0): {self:?}"),
            ));
        }
        Ok(())
    }
}

/// What a build produced.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct KdBuildStats {
    /// Nodes, inner and leaf.
    pub nodes: usize,
    /// Leaves.
    pub leaves: usize,
    /// Primitive references in the leaves.
    pub refs: usize,
    /// Depth of the deepest leaf.
    pub depth: u32,
}

const END: u32 = 0;
const PLANAR: u32 = 1;
const START: u32 = 2;

/// A split candidate packed into one sortable word: the position's order-preserving bits
/// (high 32), the type (bits 30–31) and the local primitive index (low 30 bits), so that the
/// integer order is `(position, end < planar < start, index)` and sorting and merging compare
/// one `u64` (measured: the build's sorts and merges were 13% of a 100K rebuild with a
/// two-field comparison).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
struct Event(u64);

const LOCAL_MASK: u64 = (1 << 30) - 1;

impl Event {
    #[inline]
    fn new(pos: f32, local: u32, ty: u32) -> Self {
        // `+ 0.0` turns -0 into +0 so that equal positions compare equal and sort together.
        let b = (pos + 0.0).to_bits();
        let ord = if b >> 31 != 0 { !b } else { b | 0x8000_0000 };
        Event(((ord as u64) << 32) | ((ty as u64) << 30) | (local as u64 & LOCAL_MASK))
    }
    /// The position's order-preserving bits (equal positions give equal bits).
    #[inline]
    fn pos_key(self) -> u32 {
        (self.0 >> 32) as u32
    }
    #[inline]
    fn pos(self) -> f32 {
        let ord = self.pos_key();
        f32::from_bits(if ord >> 31 != 0 {
            ord & 0x7fff_ffff
        } else {
            !ord
        })
    }
    #[inline]
    fn ty(self) -> u32 {
        (self.0 >> 30) as u32 & 3
    }
    #[inline]
    fn local(self) -> usize {
        (self.0 & LOCAL_MASK) as usize
    }
    #[inline]
    fn with_local(self, local: u32) -> Self {
        Event((self.0 & !LOCAL_MASK) | (local as u64 & LOCAL_MASK))
    }
}

fn sort_events(v: &mut [Event]) {
    v.sort_unstable();
}

/// The kd-tree builder's scratch: the event and id vectors of the nodes being split, recycled
/// within a build and, when the same scratch is passed again ([`KdTree::rebuild_with`]), across
/// builds. Whoever rebuilds a tree every frame keeps one ([`KdTreeAccel`](crate::KdTreeAccel)
/// does); a tree built once lets it drop, so that the tree keeps only its nodes and references.
#[derive(Clone, Debug, Default)]
pub struct KdBuildScratch {
    events: Vec<Vec<Event>>,
    words: Vec<Vec<u32>>,
}

impl KdBuildScratch {
    /// An empty scratch; it grows during the first build.
    pub fn new() -> Self {
        Self::default()
    }

    /// Drops pooled vectors (the later ones first) until at most `bytes` are held.
    fn trim(&mut self, bytes: usize) {
        let mut held = self.events.capacity() * std::mem::size_of::<Vec<Event>>()
            + self.words.capacity() * std::mem::size_of::<Vec<u32>>();
        let size = std::mem::size_of::<Event>();
        self.events.retain(|v| {
            held += v.capacity() * size;
            held <= bytes
        });
        self.words.retain(|v| {
            held += v.capacity() * 4;
            held <= bytes
        });
    }

    /// Bytes of heap capacity held.
    pub fn memory_bytes(&self) -> usize {
        use std::mem::size_of;
        self.events.capacity() * size_of::<Vec<Event>>()
            + self.words.capacity() * size_of::<Vec<u32>>()
            + self
                .events
                .iter()
                .map(|v| v.capacity() * size_of::<Event>())
                .sum::<usize>()
            + self.words.iter().map(|v| v.capacity() * 4).sum::<usize>()
    }

    fn ev(&mut self) -> Vec<Event> {
        let mut v = self.events.pop().unwrap_or_default();
        v.clear();
        v
    }
    fn words(&mut self) -> Vec<u32> {
        let mut v = self.words.pop().unwrap_or_default();
        v.clear();
        v
    }
    fn put_ev(&mut self, v: Vec<Event>) {
        self.events.push(v);
    }
    fn put_words(&mut self, v: Vec<u32>) {
        self.words.push(v);
    }
}

/// One node to build: its primitives (global indices; the position is the local index used
/// in events), its three sorted event lists and its voxel.
struct Task {
    prims: Vec<u32>,
    ev: [Vec<Event>; 3],
    voxel: Aabb,
    depth: u32,
}

impl Task {
    fn recycle(self, pool: &mut KdBuildScratch) {
        pool.put_words(self.prims);
        for e in self.ev {
            pool.put_ev(e);
        }
    }
}

#[derive(Default)]
struct Out {
    nodes: Vec<KdNode>,
    refs: Vec<u32>,
    depth: u32,
    leaves: usize,
}

impl Out {
    #[cfg(feature = "parallel")]
    fn append(&mut self, sub: Out, root: KdNode) -> Result<KdNode> {
        let nb = to_field(self.nodes.len())?;
        let rb = u32::try_from(self.refs.len())
            .map_err(|_| Error::Unsupported("kd-tree with more than 2^32 references".into()))?;
        self.nodes
            .extend(sub.nodes.iter().map(|n| n.relocated(nb, rb)));
        self.refs.extend_from_slice(&sub.refs);
        self.depth = self.depth.max(sub.depth);
        self.leaves += sub.leaves;
        Ok(root.relocated(nb, rb))
    }
}

fn to_field(n: usize) -> Result<u32> {
    u32::try_from(n)
        .ok()
        .filter(|&x| x <= MAX_NODE_FIELD)
        .ok_or_else(|| Error::Unsupported(format!("kd-tree too large ({n} > 2^30 entries)")))
}

struct Ctx<'a, P: KdPrimitives> {
    prims: &'a P,
    params: KdParams,
    max_depth: u32,
}

/// The best split of a task: axis, position, cost, planar primitives to the left?
struct Split {
    axis: usize,
    pos: f32,
    cost: f32,
    planar_left: bool,
}

#[inline]
fn sah(params: &KdParams, pl: f32, pr: f32, nl: usize, nr: usize) -> f32 {
    let lambda = if nl == 0 || nr == 0 {
        params.empty_bonus
    } else {
        1.0
    };
    lambda * (params.k_t + params.k_i * (pl * nl as f32 + pr * nr as f32))
}

fn find_split(task: &Task, params: &KdParams) -> Option<Split> {
    let v = &task.voxel;
    let sa = v.surface_area();
    if sa.is_nan() || sa <= 0.0 || !sa.is_finite() {
        return None;
    }
    let axis = |k: usize| best_on_axis(task, params, k, 2.0 / sa);
    #[cfg(feature = "parallel")]
    let (a, (b, c)) = if task.prims.len() >= params.parallel_min {
        rayon::join(|| axis(0), || rayon::join(|| axis(1), || axis(2)))
    } else {
        (axis(0), (axis(1), axis(2)))
    };
    #[cfg(not(feature = "parallel"))]
    let (a, (b, c)) = (axis(0), (axis(1), axis(2)));
    // The lowest cost; ties go to the lower axis (as a sequential sweep over the axes).
    [b, c].into_iter().fold(a, |best, s| match (best, s) {
        (Some(x), Some(y)) if y.cost < x.cost => Some(y),
        (None, y) => y,
        (x, _) => x,
    })
}

/// The event sweep of one axis: the cheapest split on axis `k` (`inv_sa = 2 / SA(V)`).
fn best_on_axis(task: &Task, params: &KdParams, k: usize, inv_sa: f32) -> Option<Split> {
    let n = task.prims.len();
    let v = &task.voxel;
    let ev = &task.ev[k];
    let ext = v.extent();
    let mut best: Option<Split> = None;
    let (lo, hi) = (v.min[k], v.max[k]);
    if lo >= hi || lo.is_nan() || hi.is_nan() {
        return None;
    }
    // SA(V_L)/SA(V) = 2·(a·b + (p − lo)·(a + b)) / SA(V), a and b the other two extents.
    let (ea, eb) = (ext[(k + 1) % 3], ext[(k + 2) % 3]);
    let (ab, apb) = (ea * eb, ea + eb);
    let (mut nl, mut nr) = (0usize, n);
    let mut i = 0;
    while i < ev.len() {
        let key = ev[i].pos_key();
        let p = ev[i].pos();
        let mut cnt = [0usize; 3];
        while i < ev.len() && ev[i].pos_key() == key {
            cnt[ev[i].ty() as usize] += 1;
            i += 1;
        }
        let [pe, np, ps] = cnt;
        nr -= np + pe;
        if p > lo && p < hi {
            let pl = (ab + (p - lo) * apb) * inv_sa;
            let pr = (ab + (hi - p) * apb) * inv_sa;
            let cl = sah(params, pl, pr, nl + np, nr);
            let (cost, planar_left) = if np == 0 {
                (cl, true)
            } else {
                let cr = sah(params, pl, pr, nl, nr + np);
                if cl <= cr {
                    (cl, true)
                } else {
                    (cr, false)
                }
            };
            if best.as_ref().is_none_or(|b| cost < b.cost) {
                best = Some(Split {
                    axis: k,
                    pos: p,
                    cost,
                    planar_left,
                });
            }
        }
        nl += ps + np;
    }
    best
}

const BOTH: u8 = 0;
const LEFT: u8 = 1;
const RIGHT: u8 = 2;

fn make_leaf(task: Task, out: &mut Out, pool: &mut KdBuildScratch) -> Result<KdNode> {
    let first = u32::try_from(out.refs.len())
        .map_err(|_| Error::Unsupported("kd-tree with more than 2^32 references".into()))?;
    let count = to_field(task.prims.len())?;
    out.refs.extend_from_slice(&task.prims);
    out.depth = out.depth.max(task.depth);
    out.leaves += 1;
    task.recycle(pool);
    Ok(KdNode::leaf(first, count))
}

fn push_box_events(ev: &mut [Vec<Event>; 3], b: &Aabb, local: u32) {
    for (k, e) in ev.iter_mut().enumerate() {
        if b.min[k] == b.max[k] {
            e.push(Event::new(b.min[k], local, PLANAR));
        } else {
            e.push(Event::new(b.min[k], local, START));
            e.push(Event::new(b.max[k], local, END));
        }
    }
}

/// Destination tags of a one-sided primitive's events (with its local index in the child; one
/// array read per event instead of a side and a renumbering array).
const TO_LEFT: u32 = 1 << 31;
const TO_RIGHT: u32 = 1 << 30;

/// Pushes the events of `new` from `*cursor` that sort before `e`, then `e`.
#[inline(always)]
fn push_merged(e: Event, new: &[Event], cursor: &mut usize, out: &mut Vec<Event>) {
    while *cursor < new.len() && new[*cursor] < e {
        out.push(new[*cursor]);
        *cursor += 1;
    }
    out.push(e);
}

/// One pass over a parent's sorted events `src` of one axis: the events of one-sided
/// primitives, renumbered by their tags in `dest` ([`TO_LEFT`] / [`TO_RIGHT`] with the child's
/// local index, monotonic so the order is kept; 0 = straddling, dropped), merged with
/// the sorted events `new_l` / `new_r` of the re-clipped straddling primitives into `out_l` /
/// `out_r`.
fn filter_merge(
    src: &[Event],
    dest: &[u32],
    new_l: &[Event],
    new_r: &[Event],
    out_l: &mut Vec<Event>,
    out_r: &mut Vec<Event>,
) {
    out_l.reserve(src.len() + new_l.len());
    out_r.reserve(src.len() + new_r.len());
    let (mut i, mut j) = (0, 0);
    for e in src {
        let t = dest[e.local()];
        if t & TO_LEFT != 0 {
            push_merged(e.with_local(t & !TO_LEFT), new_l, &mut i, out_l);
        } else if t & TO_RIGHT != 0 {
            push_merged(e.with_local(t & !TO_RIGHT), new_r, &mut j, out_r);
        }
    }
    out_l.extend_from_slice(&new_l[i..]);
    out_r.extend_from_slice(&new_r[j..]);
}

/// Splits `task` at `s` into the two child tasks.
fn split_task<P: KdPrimitives>(
    task: Task,
    s: &Split,
    ctx: &Ctx<'_, P>,
    pool: &mut KdBuildScratch,
) -> Result<(Task, Task)> {
    let n = task.prims.len();
    let (k, p) = (s.axis, s.pos);
    // Classification (one pass over the split axis' events).
    let mut side = pool.words();
    side.resize(n, BOTH as u32);
    for e in &task.ev[k] {
        let l = e.local();
        let ep = e.pos();
        match e.ty() {
            END if ep <= p => side[l] = LEFT as u32,
            START if ep >= p => side[l] = RIGHT as u32,
            PLANAR => {
                if ep < p || (ep == p && s.planar_left) {
                    side[l] = LEFT as u32;
                } else if ep > p || (ep == p && !s.planar_left) {
                    side[l] = RIGHT as u32;
                }
            }
            _ => {}
        }
    }
    let (vl, vr) = split_voxel(&task.voxel, k, p);
    // Straddling primitives: clip to each child; give every child primitive its local index.
    let mut prims_l = pool.words();
    let mut prims_r = pool.words();
    let mut new_l: [Vec<Event>; 3] = [pool.ev(), pool.ev(), pool.ev()];
    let mut new_r: [Vec<Event>; 3] = [pool.ev(), pool.ev(), pool.ev()];
    for (tag, &g) in side.iter_mut().zip(&task.prims) {
        let sd = *tag as u8;
        // From here on `tag` is the destination of the primitive's old events.
        *tag = 0;
        if sd == LEFT || sd == BOTH {
            let cl = if sd == BOTH {
                ctx.prims.clip(g, &vl)
            } else {
                None
            };
            if sd == LEFT || cl.is_some() {
                let li = prims_l.len() as u32;
                prims_l.push(g);
                match cl {
                    Some(b) => push_box_events(&mut new_l, &b, li),
                    None => *tag = TO_LEFT | li,
                }
            }
        }
        if sd == RIGHT || sd == BOTH {
            let cr = if sd == BOTH {
                ctx.prims.clip(g, &vr)
            } else {
                None
            };
            if sd == RIGHT || cr.is_some() {
                let ri = prims_r.len() as u32;
                prims_r.push(g);
                match cr {
                    Some(b) => push_box_events(&mut new_r, &b, ri),
                    None => *tag = TO_RIGHT | ri,
                }
            }
        }
    }
    to_field(prims_l.len().max(prims_r.len()))?;
    let mut ev_l: [Vec<Event>; 3] = [pool.ev(), pool.ev(), pool.ev()];
    let mut ev_r: [Vec<Event>; 3] = [pool.ev(), pool.ev(), pool.ev()];
    {
        let maps = &side[..];
        let [n0, n1, n2] = &mut new_l;
        let [m0, m1, m2] = &mut new_r;
        let [l0, l1, l2] = &mut ev_l;
        let [r0, r1, r2] = &mut ev_r;
        let [s0, s1, s2] = &task.ev;
        let job = |src: &[Event], nl: &mut Vec<Event>, nr: &mut Vec<Event>, ol, or| {
            sort_events(nl);
            sort_events(nr);
            filter_merge(src, maps, nl, nr, ol, or);
        };
        #[cfg(feature = "parallel")]
        if n >= ctx.params.parallel_min {
            rayon::join(
                || job(s0, n0, m0, l0, r0),
                || rayon::join(|| job(s1, n1, m1, l1, r1), || job(s2, n2, m2, l2, r2)),
            );
        } else {
            job(s0, n0, m0, l0, r0);
            job(s1, n1, m1, l1, r1);
            job(s2, n2, m2, l2, r2);
        }
        #[cfg(not(feature = "parallel"))]
        {
            job(s0, n0, m0, l0, r0);
            job(s1, n1, m1, l1, r1);
            job(s2, n2, m2, l2, r2);
        }
    }
    let depth = task.depth + 1;
    task.recycle(pool);
    pool.put_words(side);
    for v in new_l.into_iter().chain(new_r) {
        pool.put_ev(v);
    }
    Ok((
        Task {
            prims: prims_l,
            ev: ev_l,
            voxel: vl,
            depth,
        },
        Task {
            prims: prims_r,
            ev: ev_r,
            voxel: vr,
            depth,
        },
    ))
}

fn build_node<P: KdPrimitives>(
    task: Task,
    ctx: &Ctx<'_, P>,
    out: &mut Out,
    pool: &mut KdBuildScratch,
) -> Result<KdNode> {
    let n = task.prims.len();
    if n == 0 || task.depth >= ctx.max_depth {
        return make_leaf(task, out, pool);
    }
    let split = match find_split(&task, &ctx.params) {
        Some(s) if s.cost < ctx.params.k_i * n as f32 => s,
        _ => return make_leaf(task, out, pool),
    };
    let (lt, rt) = split_task(task, &split, ctx, pool)?;
    let c = to_field(out.nodes.len())?;
    out.nodes.push(KdNode::default());
    out.nodes.push(KdNode::default());
    let (ln, rn);
    #[cfg(feature = "parallel")]
    {
        if n >= ctx.params.parallel_min {
            let sub = |t: Task| {
                let mut o = Out::default();
                let mut pl = KdBuildScratch::default();
                build_node(t, ctx, &mut o, &mut pl).map(|root| (root, o))
            };
            let (a, b) = rayon::join(|| sub(lt), || sub(rt));
            let (ra, oa) = a?;
            let (rb, ob) = b?;
            ln = out.append(oa, ra)?;
            rn = out.append(ob, rb)?;
        } else {
            ln = build_node(lt, ctx, out, pool)?;
            rn = build_node(rt, ctx, out, pool)?;
        }
    }
    #[cfg(not(feature = "parallel"))]
    {
        ln = build_node(lt, ctx, out, pool)?;
        rn = build_node(rt, ctx, out, pool)?;
    }
    out.nodes[c as usize] = ln;
    out.nodes[c as usize + 1] = rn;
    Ok(KdNode::inner(split.axis, split.pos, c))
}

impl KdTree {
    /// Rebuilds the tree over `prims` with a builder scratch of its own, dropped on return (a
    /// tree built once); [`KdTree::rebuild_with`] keeps the caller's scratch for the next build.
    pub fn rebuild<P: KdPrimitives>(
        &mut self,
        prims: &P,
        params: &KdParams,
    ) -> Result<KdBuildStats> {
        self.rebuild_with(prims, params, &mut KdBuildScratch::default())
    }

    /// Rebuilds the tree over `prims`, after checking its estimated size (`estimate_bytes`)
    /// against the memory budget (`crate::budget`); reusing the node and reference buffers of
    /// the previous build and the event buffers of `scratch`, which keeps them for the next.
    /// Primitives whose [`KdPrimitives::bounds`] is `None` are left out. The result depends
    /// neither on the number of threads nor on what `scratch` held.
    pub fn rebuild_with<P: KdPrimitives>(
        &mut self,
        prims: &P,
        params: &KdParams,
        scratch: &mut KdBuildScratch,
    ) -> Result<KdBuildStats> {
        params.check()?;
        let n = prims.len();
        to_field(n)?;
        crate::budget::check(
            || format!("the kd-tree of {n} triangles"),
            estimate_bytes(n),
        )?;
        let pool = scratch;
        let mut task = Task {
            prims: pool.words(),
            ev: [pool.ev(), pool.ev(), pool.ev()],
            voxel: Aabb::EMPTY,
            depth: 0,
        };
        for i in 0..n as u32 {
            if let Some(b) = prims.bounds(i) {
                let local = task.prims.len() as u32;
                task.prims.push(i);
                task.voxel = task.voxel.union(b);
                push_box_events(&mut task.ev, &b, local);
            }
        }
        {
            let [ex, ey, ez] = &mut task.ev;
            #[cfg(feature = "parallel")]
            rayon::join(
                || sort_events(ex),
                || rayon::join(|| sort_events(ey), || sort_events(ez)),
            );
            #[cfg(not(feature = "parallel"))]
            for e in [ex, ey, ez] {
                sort_events(e);
            }
        }
        self.bounds = task.voxel;
        let ctx = Ctx {
            prims,
            params: *params,
            max_depth: params.max_depth(task.prims.len()),
        };
        let mut out = Out {
            nodes: std::mem::take(&mut self.nodes),
            refs: std::mem::take(&mut self.refs),
            depth: 0,
            leaves: 0,
        };
        out.nodes.clear();
        out.refs.clear();
        out.nodes.push(KdNode::default());
        let root = build_node(task, &ctx, &mut out, pool)?;
        out.nodes[0] = root;
        self.nodes = out.nodes;
        self.refs = out.refs;
        self.depth = out.depth;
        // The tree and the scratch kept for the next build stay within the estimate.
        pool.trim((estimate_bytes(n) as usize).saturating_sub(self.memory_bytes()));
        Ok(KdBuildStats {
            nodes: self.nodes.len(),
            leaves: out.leaves,
            refs: self.refs.len(),
            depth: self.depth,
        })
    }
}

/// Bytes a kd-tree rebuild over `n` primitives holds at its peak, checked against the memory
/// budget before anything is allocated: the build's scratch (per primitive two events of 8 bytes
/// on each axis and a 4-byte id, for the root's lists and its children's at once: 2 × 52 bytes)
/// and the tree, at [`EST_TREE_BYTES_PER_PRIM`] bytes per primitive (references duplicated by
/// the splits and 8-byte nodes). `tests/budget.rs` checks the tree's measured
/// [`KdTree::memory_bytes`] against it on real and procedural scenes.
pub(crate) fn estimate_bytes(n: usize) -> u64 {
    n as u64 * (EST_SCRATCH_BYTES_PER_PRIM + EST_TREE_BYTES_PER_PRIM)
}

/// The build's scratch bytes per primitive in [`estimate_bytes`].
pub(crate) const EST_SCRATCH_BYTES_PER_PRIM: u64 = 2 * 52;

/// The tree's bytes per primitive in [`estimate_bytes`].
pub(crate) const EST_TREE_BYTES_PER_PRIM: u64 = 40;
