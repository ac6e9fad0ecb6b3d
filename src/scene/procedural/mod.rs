//! Procedural animated scenes written by the project: deterministic (seeded), parameterised by
//! triangle count (1K to 1M), each with a framing camera.
//!
//! | name | motion | seed scene |
//! |---|---|---|
//! | `wave` | tessellated sheet with a travelling wave (smooth deformation, like cloth) | — |
//! | `marbles` | tessellated spheres bouncing rigidly on a floor | "Marbles" |
//! | `twister` | five articulated chains of cylinders bending at joints, linear-blend skinned | "Hand", "Toys" |
//! | `explode` | a closed sphere whose triangles fly apart (incoherent motion) | — |
//!
//! The built-in default animation is `twister` at 16K triangles (the size of the seed's Hand).

mod explode;
mod marbles;
mod mesh;
mod rng;
mod twister;
mod wave;

pub use rng::Rng;

use super::Scene;
use crate::error::{Error, Result};

/// The procedural scenes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Procedural {
    /// A rippling sheet.
    Wave,
    /// Spheres falling and bouncing in a box.
    Marbles,
    /// A twisting, bending column.
    Twister,
    /// A sphere of triangles flying apart.
    Explode,
}

/// Triangle count of the built-in default animation.
pub const DEFAULT_TRIANGLES: usize = 16_000;

impl Procedural {
    /// All procedural scenes.
    pub const ALL: [Procedural; 4] = [
        Procedural::Wave,
        Procedural::Marbles,
        Procedural::Twister,
        Procedural::Explode,
    ];

    /// The scene's name.
    pub fn name(self) -> &'static str {
        match self {
            Procedural::Wave => "wave",
            Procedural::Marbles => "marbles",
            Procedural::Twister => "twister",
            Procedural::Explode => "explode",
        }
    }

    /// The scene called `name`, if any.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == name)
    }

    /// Builds the scene with about `triangles` triangles (within a few percent; clamped to
    /// 64..=4M) from `seed`.
    pub fn build(self, triangles: usize, seed: u64) -> Result<Scene> {
        if !(64..=4_000_000).contains(&triangles) {
            return Err(Error::arg(
                "triangles",
                format!("{triangles} is outside 64..=4000000"),
            ));
        }
        match self {
            Procedural::Wave => wave::build(triangles),
            Procedural::Marbles => marbles::build(triangles, seed),
            Procedural::Twister => twister::build(triangles),
            Procedural::Explode => explode::build(triangles, seed),
        }
    }
}

/// The built-in default animation: `twister` with [`DEFAULT_TRIANGLES`] triangles.
pub fn default_scene() -> Result<Scene> {
    Procedural::Twister.build(DEFAULT_TRIANGLES, 1)
}
