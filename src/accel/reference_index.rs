//! The f64 reference made fast enough to check every ray of a frame: a candidate filter in front
//! of [`Reference`]'s own test. Brute force costs one f64 watertight test per triangle and ray
//! (4.7K triangles × 1M rays is minutes on two cores); this index tests only the triangles near
//! the ray's line, with the very same test, and picks the same winner.
//!
//! What it does (`docs/verify-bounds.md`, "The reference index"):
//! * a median-split BVH over the frame's non-degenerate triangles ([`is_degenerate`] ones are
//!   never hit by the reference, so they are left out as brute force skips them);
//! * a node is entered when the ray's whole LINE `o + s·d`, `s ∈ ℝ`, passes through its box
//!   grown by a margin `m = 10⁻³ · (S + |o|∞)` (`S`: the largest vertex coordinate magnitude):
//!   no `t` range is used, because brute force accepts any `t` the f64 test computes in
//!   `[t_min, t_max]`, and on a grazing triangle that `t` is not the geometric one;
//! * every triangle of an entered leaf runs [`intersect_f64`] and the surface filter
//!   (back faces of single-sided meshes, masked texels: `accept_hit`) exactly as brute force
//!   does, and the closest hit wins with brute force's tie rule (smaller `t`, then smaller index).
//!
//! Why it returns brute force's hit: the f64 test accepts a triangle only when the line passes
//! within `δ ≈ 64 ε R² / ℓ` of it (`ε = 2⁻⁵³`, `R = S + |o|∞`, `ℓ` the triangle's shortest
//! projected edge: the edge functions' rounding), and the slab test's own rounding is below
//! `ε R` in space, so the margin `m` admits every triangle the f64 test can accept unless
//! `ℓ < 64 ε R / 10⁻³ ≈ 7·10⁻¹¹ R`; there the f64 test's verdict is itself rounding noise. The
//! tests compare the index with brute force on every ray of real frames and on the hard cases.

use super::{RefHit, Reference};
use crate::geom::is_degenerate;
use crate::geom::watertight::{intersect_f64, RayPre64, TriHit64};
use crate::math::{Hit, Ray};
use crate::scene::hit_filter::accept_hit;
use crate::scene::Frame;
use glam::DVec3;

/// Triangles per leaf at most.
const LEAF: usize = 4;
/// The margin's factor of `S + |o|∞` (see the module docs).
const MARGIN: f64 = 1e-3;

#[derive(Clone, Copy, Debug)]
struct Node {
    lo: DVec3,
    hi: DVec3,
    /// Leaf: first index into `order`; inner: index of the first child (the second follows it).
    first: u32,
    /// Leaf: triangle count (≥ 1); inner: 0.
    count: u32,
}

/// A candidate filter over one frame for the f64 [`Reference`] (see the module docs).
#[derive(Clone, Debug, Default)]
pub(crate) struct ReferenceIndex {
    nodes: Vec<Node>,
    order: Vec<u32>,
    /// Largest coordinate magnitude of the indexed triangles' vertices.
    extent: f64,
}

impl ReferenceIndex {
    /// Builds the index over `frame`'s triangles (median splits of the centroids, O(n log n)).
    pub(crate) fn new(frame: &Frame) -> Self {
        let mut order = Vec::with_capacity(frame.len());
        let mut boxes = Vec::with_capacity(frame.len());
        let mut extent = 0.0f64;
        for i in 0..frame.len() as u32 {
            let [a, b, c] = frame.tri(i);
            if is_degenerate(a, b, c) {
                continue;
            }
            let (a, b, c) = (a.as_dvec3(), b.as_dvec3(), c.as_dvec3());
            let (lo, hi) = (a.min(b).min(c), a.max(b).max(c));
            extent = extent
                .max(lo.abs().max_element())
                .max(hi.abs().max_element());
            order.push(i);
            boxes.push((lo, hi));
        }
        let mut index = Self {
            nodes: Vec::with_capacity(2 * order.len() / LEAF + 1),
            order,
            extent,
        };
        if !index.order.is_empty() {
            index.build(&boxes);
        }
        index
    }

    /// Splits the root range until every leaf holds at most [`LEAF`] triangles.
    fn build(&mut self, boxes: &[(DVec3, DVec3)]) {
        // `order` holds triangle ids; `slot[k]` is the box of `order[k]`'s triangle, permuted
        // with it, so the split needs no lookup by id.
        let mut slot: Vec<(DVec3, DVec3)> = boxes.to_vec();
        let n = self.order.len();
        self.nodes.push(leaf_node(&slot, 0, n));
        let mut stack = vec![(0usize, 0usize, n)];
        while let Some((node, start, end)) = stack.pop() {
            if end - start <= LEAF {
                continue;
            }
            let (clo, chi) = slot[start..end].iter().fold(
                (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
                |(lo, hi), (a, b)| {
                    let c = (*a + *b) * 0.5;
                    (lo.min(c), hi.max(c))
                },
            );
            let axis = (chi - clo).max_position();
            let mid = start + (end - start) / 2;
            let mut pairs: Vec<(u32, (DVec3, DVec3))> = self.order[start..end]
                .iter()
                .copied()
                .zip(slot[start..end].iter().copied())
                .collect();
            pairs.select_nth_unstable_by(mid - start, |x, y| {
                let cx = x.1 .0[axis] + x.1 .1[axis];
                let cy = y.1 .0[axis] + y.1 .1[axis];
                cx.total_cmp(&cy).then(x.0.cmp(&y.0))
            });
            for (k, (id, b)) in pairs.into_iter().enumerate() {
                self.order[start + k] = id;
                slot[start + k] = b;
            }
            let left = self.nodes.len();
            self.nodes.push(leaf_node(&slot, start, mid));
            self.nodes.push(leaf_node(&slot, mid, end));
            self.nodes[node].first = left as u32;
            self.nodes[node].count = 0;
            stack.push((left, start, mid));
            stack.push((left + 1, mid, end));
        }
    }

    /// The reference's closest hit of `ray` in `frame` (the frame the index was built over):
    /// the same result as [`Reference::intersect64`].
    pub(crate) fn intersect64(&self, frame: &Frame, ray: &Ray) -> Option<RefHit> {
        if !ray.is_valid() || self.nodes.is_empty() {
            return None;
        }
        let p = RayPre64::new(ray);
        let o = ray.origin.as_dvec3();
        let d = ray.dir.as_dvec3();
        let m = MARGIN * (self.extent + o.abs().max_element());
        let mut best: Option<(u32, TriHit64)> = None;
        // Median splits halve every range, so the tree is at most 32 levels deep for u32
        // triangle counts and this depth-first stack (one pop, two pushes per level) holds at
        // most 33 entries: no allocation per ray.
        let mut stack = [0u32; 64];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let node = self.nodes[stack[top] as usize];
            if !line_meets_box(o, d, node.lo - m, node.hi + m) {
                continue;
            }
            if node.count == 0 {
                stack[top] = node.first;
                stack[top + 1] = node.first + 1;
                top += 2;
                continue;
            }
            let (s, e) = (node.first as usize, (node.first + node.count) as usize);
            for &i in &self.order[s..e] {
                let [a, b, c] = frame.tri(i);
                if let Some(h) = intersect_f64(&p, a, b, c) {
                    if !accept_hit(frame, i, [a, b, c], ray.origin, ray.dir) {
                        continue;
                    }
                    let better = match best {
                        None => true,
                        Some((bi, bh)) => h.t < bh.t || (h.t == bh.t && i < bi),
                    };
                    if better {
                        best = Some((i, h));
                    }
                }
            }
        }
        best.map(|(i, h)| Reference::ref_hit(frame, i, h))
    }

    /// [`Self::intersect64`] as a plain hit.
    pub(crate) fn intersect(&self, frame: &Frame, ray: &Ray) -> Option<Hit> {
        self.intersect64(frame, ray).map(|r| r.hit)
    }
}

/// A node covering `slot[start..end]` as a leaf (its kind is fixed when it is split).
fn leaf_node(slot: &[(DVec3, DVec3)], start: usize, end: usize) -> Node {
    let (lo, hi) = slot[start..end].iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), (a, b)| (lo.min(*a), hi.max(*b)),
    );
    Node {
        lo,
        hi,
        first: start as u32,
        count: (end - start) as u32,
    }
}

/// True when the line `o + s·d` (`s` over all reals) meets the box `[lo, hi]`. Divisions, not
/// reciprocals: a tiny `d[k]` gives a huge or infinite quotient, never NaN (`d` is finite and
/// nonzero on a valid ray; an axis with `d[k] = 0` is tested by the origin's coordinate).
fn line_meets_box(o: DVec3, d: DVec3, lo: DVec3, hi: DVec3) -> bool {
    let (mut s0, mut s1) = (f64::NEG_INFINITY, f64::INFINITY);
    for k in 0..3 {
        if d[k] == 0.0 {
            if o[k] < lo[k] || o[k] > hi[k] {
                return false;
            }
            continue;
        }
        let a = (lo[k] - o[k]) / d[k];
        let b = (hi[k] - o[k]) / d[k];
        let (a, b) = if a <= b { (a, b) } else { (b, a) };
        s0 = s0.max(a);
        s1 = s1.min(b);
    }
    s0 <= s1
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3A;

    #[test]
    fn line_test_has_no_range_and_no_nan() {
        let (lo, hi) = (DVec3::splat(-1.0), DVec3::splat(1.0));
        // Behind the origin counts: the line has no range.
        assert!(line_meets_box(DVec3::new(0.0, 0.0, 5.0), DVec3::Z, lo, hi));
        // Origin on a face, direction component tiny: no 0·inf.
        let d = DVec3::new(1e-320, 1.0, 0.0);
        assert!(line_meets_box(DVec3::new(-1.0, 0.0, 0.0), d, lo, hi));
        assert!(!line_meets_box(DVec3::new(0.0, 0.0, 1.5), d, lo, hi));
    }

    #[test]
    fn ties_and_misses_match_brute_force() {
        // Two coplanar triangles sharing an edge, a third one behind: rays through the shared
        // edge and vertex tie on t, and the smaller index must win as in brute force.
        let v = [
            Vec3A::new(0.0, 0.0, 0.0),
            Vec3A::new(1.0, 0.0, 0.0),
            Vec3A::new(0.0, 1.0, 0.0),
            Vec3A::new(1.0, 1.0, 0.0),
            Vec3A::new(-2.0, -2.0, -1.0),
            Vec3A::new(3.0, -2.0, -1.0),
            Vec3A::new(0.0, 3.0, -1.0),
        ];
        let frame = Frame::from_triangles(v.to_vec(), vec![[1, 3, 2], [0, 1, 2], [4, 5, 6]])
            .expect("valid frame");
        let index = ReferenceIndex::new(&frame);
        for (x, y) in [
            (0.5, 0.5),
            (0.0, 0.0),
            (1.0, 0.0),
            (0.25, 0.25),
            (2.5, 2.5),
            (0.7, 0.2),
        ] {
            let ray = Ray::new(Vec3A::new(x, y, 2.0), Vec3A::new(0.0, 0.0, -1.0));
            assert_eq!(
                index.intersect64(&frame, &ray),
                Reference.intersect64(&frame, &ray)
            );
        }
    }
}

#[cfg(all(test, feature = "gltf"))]
mod real_scenes {
    use super::*;
    use crate::io::{load_scene, LoadOptions};
    use glam::Vec3A;

    /// Deterministic rays: camera rays over the frame's bounds, rays from vertices (origins on
    /// triangles), along edges (the ray runs through shared vertices), and axis-parallel rays
    /// through vertices (zero direction components, origins on box planes).
    fn probe_rays(frame: &Frame) -> Vec<Ray> {
        let (mut lo, mut hi) = (Vec3A::splat(f32::INFINITY), Vec3A::splat(f32::NEG_INFINITY));
        for p in frame.positions() {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        let c = (lo + hi) * 0.5;
        let eye = c + (hi - lo) * Vec3A::new(0.9, 0.4, 1.7);
        let mut rays = Vec::new();
        for y in 0..48 {
            for x in 0..48 {
                let target = lo + (hi - lo) * Vec3A::new(x as f32 / 47.0, y as f32 / 47.0, 0.5);
                rays.push(Ray::new(eye, target - eye));
            }
        }
        let step = (frame.len() / 300).max(1);
        for i in (0..frame.len() as u32).step_by(step) {
            let [a, b, _] = frame.tri(i);
            rays.push(Ray::new(a, b - a));
            rays.push(Ray::new(eye, a - eye));
            rays.push(Ray::new(a + (b - a) * 0.5, c - a));
            for axis in [Vec3A::X, Vec3A::NEG_Y, Vec3A::Z] {
                rays.push(Ray::new(a - axis * 10.0, axis));
            }
        }
        rays
    }

    #[test]
    fn index_equals_brute_force_on_real_frames() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/assets");
        let files = [
            "khronos_Fox/Fox.glb",
            "khronos_CesiumMilkTruck/CesiumMilkTruck.glb",
            "khronos_MorphStressTest/MorphStressTest.gltf",
        ];
        let mut checked = 0;
        for f in files {
            let path = root.join(f);
            if !path.exists() {
                eprintln!("skipped (not here): {}", path.display());
                continue;
            }
            let scene = load_scene(&path, &LoadOptions::default()).expect("shared asset loads");
            let mut frame = scene.frame();
            for t in [0.0, 0.37, 1.1] {
                scene.evaluate(t, &mut frame);
                let index = ReferenceIndex::new(&frame);
                for ray in probe_rays(&frame) {
                    assert_eq!(
                        index.intersect64(&frame, &ray),
                        Reference.intersect64(&frame, &ray),
                        "{f} t={t} ray {ray:?}"
                    );
                    checked += 1;
                }
            }
        }
        assert!(
            checked > 0 || std::env::var_os("CI").is_none(),
            "no shared asset in CI"
        );
    }
}
