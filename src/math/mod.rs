//! Geometric vocabulary shared by every structure: boxes, rays, hits.

mod aabb;
mod ray;

pub use aabb::Aabb;
pub use ray::{Hit, Ray};

/// `gamma(n) = n·ε / (1 − n·ε)` with `ε = 2⁻²⁴` (pbrt-v4, §6.8.1): the relative error bound of
/// `n` successive f32 roundings.
#[inline]
pub(crate) const fn gamma(n: i32) -> f32 {
    let e = f32::EPSILON * 0.5;
    (n as f32 * e) / (1.0 - n as f32 * e)
}

/// The factor by which slab-test exit distances are scaled so that rounding never produces a
/// false miss: `1 + 2·gamma(3)` (pbrt-v4 `Bounds3::IntersectP`; Ize, JCGT 2013).
pub(crate) const SLAB_EXIT_SCALE: f32 = 1.0 + 2.0 * gamma(3);

/// The factor by which a closest hit's `t` is scaled before it prunes a box: a box is skipped
/// only when its computed entry distance exceeds `t · ENTRY_PAD`, so a triangle the kernel hits
/// at `t` (or at a tie with it) is never pruned by the rounding of the slab test's entry
/// (`(1 + γ₃)`) and of the kernel's own depth (`1 / (1 − γ₁₀)`), with one more rounding for the
/// product: `1 + 2·gamma(8)` (derived in `docs/bvh.md`, "The entry pad").
pub(crate) const ENTRY_PAD: f32 = 1.0 + 2.0 * gamma(8);
