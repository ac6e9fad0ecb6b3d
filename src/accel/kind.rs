//! Choosing a structure at run time. [`Accel`] has an associated scratch type, so it is not
//! object safe; the edge of the program names a structure with [`AccelKind`] and hands the
//! concrete value to an [`AccelVisitor`], which is generic over it.

use super::{Accel, BruteF32, Grid, Kernel, Reference};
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
    /// Per-frame uniform grid, 3D-DDA per ray.
    Grid,
    /// Per-frame uniform grid, coherent grid traversal of `n × n` packets (2, 4, 8, 16).
    GridCgt(u32),
}

impl AccelKind {
    /// Every kind, in report order.
    pub const ALL: &'static [AccelKind] = &[
        AccelKind::Reference,
        AccelKind::Brute,
        AccelKind::BruteMt,
        AccelKind::Grid,
        AccelKind::GridCgt(8),
        AccelKind::GridCgt(2),
        AccelKind::GridCgt(4),
        AccelKind::GridCgt(16),
    ];

    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            AccelKind::Reference => "reference",
            AccelKind::Brute => "brute",
            AccelKind::BruteMt => "brute-mt",
            AccelKind::Grid => "grid",
            AccelKind::GridCgt(2) => "grid-cgt2",
            AccelKind::GridCgt(4) => "grid-cgt4",
            AccelKind::GridCgt(16) => "grid-cgt16",
            AccelKind::GridCgt(_) => "grid-cgt",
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
            AccelKind::Grid => v.visit(Grid::dda()),
            AccelKind::GridCgt(n) => v.visit(Grid::cgt(n).unwrap_or_default()),
        }
    }
}

/// Code that runs with a concrete structure chosen at run time.
pub trait AccelVisitor {
    type Output;
    fn visit<A: Accel + 'static>(self, accel: A) -> Self::Output;
}
