//! Choosing a structure at run time. [`Accel`] has an associated scratch type, so it is not
//! object safe; the edge of the program names a structure with [`AccelKind`] and hands the
//! concrete value to an [`AccelVisitor`], which is generic over it.

use super::kdtree::{KdMode, KdTreeAccel};
use super::{Accel, BruteF32, Kernel, Reference};
use crate::error::{Error, Result};

/// The structures the CLI and the report can run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum AccelKind {
    /// f64 brute force: the truth.
    Reference,
    /// f32 watertight brute force.
    Brute,
    /// f32 Möller–Trumbore brute force (not watertight).
    BruteMt,
    /// SAH kd-tree rebuilt per frame, single rays.
    KdTree,
    /// SAH kd-tree, 4-ray packets.
    KdTreePacket,
    /// SAH kd-tree, frustum traversal of tiles (MLRTA-style entry points).
    KdTreeFrustum,
}

impl AccelKind {
    /// Every kind, in report order.
    pub const ALL: &'static [AccelKind] = &[
        AccelKind::Reference,
        AccelKind::Brute,
        AccelKind::BruteMt,
        AccelKind::KdTree,
        AccelKind::KdTreePacket,
        AccelKind::KdTreeFrustum,
    ];

    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            AccelKind::Reference => "reference",
            AccelKind::Brute => "brute",
            AccelKind::BruteMt => "brute-mt",
            AccelKind::KdTree => "kdtree",
            AccelKind::KdTreePacket => "kdtree-packet",
            AccelKind::KdTreeFrustum => "kdtree-frustum",
        }
    }

    /// Parses a name from [`AccelKind::ALL`].
    pub fn parse(s: &str) -> Result<Self> {
        Self::ALL
            .iter()
            .copied()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                let names: Vec<_> = Self::ALL.iter().map(|k| k.name()).collect();
                Error::arg(
                    "accel",
                    format!(
                        "unknown structure `{s}` (expected one of {})",
                        names.join(", ")
                    ),
                )
            })
    }

    /// Builds the structure (empty; call [`Accel::update`]) and hands it to `v`.
    pub fn visit<V: AccelVisitor>(self, v: V) -> V::Output {
        match self {
            AccelKind::Reference => v.visit(Reference),
            AccelKind::Brute => v.visit(BruteF32::default()),
            AccelKind::BruteMt => v.visit(BruteF32 {
                kernel: Kernel::MollerTrumbore,
            }),
            AccelKind::KdTree => v.visit(KdTreeAccel::new(KdMode::Single)),
            AccelKind::KdTreePacket => v.visit(KdTreeAccel::new(KdMode::Packet)),
            AccelKind::KdTreeFrustum => v.visit(KdTreeAccel::new(KdMode::Frustum)),
        }
    }
}

/// Code that runs with a concrete structure chosen at run time.
pub trait AccelVisitor {
    type Output;
    fn visit<A: Accel + 'static>(self, accel: A) -> Self::Output;
}
