//! Lights and the shading model of the full mode ("Y" in the lecture notes' X/Y frame rates:
//! ray casting plus shading and hard shadows).
//!
//! Radiance at a hit with albedo `ρ`, shading normal `n` (turned to face the viewer) and lights
//! `l` of intensity `I_l` in direction `ℓ_l` (unit, towards the light):
//! `L = ρ · (a + Σ_l V_l · I_l · max(0, n·ℓ_l)) + E`, with the material's emission `E` (its
//! base colour `ρ` from [`crate::scene::Appearance::base_color`]), ambient `a` and visibility `V_l ∈ {0, 1}`
//! from one shadow ray per light. A light on the far side of the triangle's plane (seen from the
//! viewer's side) contributes nothing and needs no shadow ray.

use crate::scene::Camera;
use glam::Vec3A;

/// A light of the full shading mode.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum Light {
    /// A point light at `position` (a studio light: no distance falloff), intensity `intensity`.
    Point {
        /// World-space position.
        position: Vec3A,
        /// Irradiance scale (1 = full albedo under normal incidence).
        intensity: f32,
    },
    /// A directional light shining along `direction` (from the light towards the scene).
    Directional {
        /// Direction the light travels (need not be unit).
        direction: Vec3A,
        /// Irradiance scale.
        intensity: f32,
    },
}

impl Light {
    /// A point light.
    pub fn point(position: Vec3A, intensity: f32) -> Self {
        Light::Point {
            position,
            intensity,
        }
    }

    /// A directional light.
    pub fn directional(direction: Vec3A, intensity: f32) -> Self {
        Light::Directional {
            direction,
            intensity,
        }
    }

    /// The default key light when the scene has none: a point light above and to the right of
    /// the camera, a third of the way towards the target, at `(0.8·r + 1.0·u + 0.35·f)·D` from the
    /// eye (`r, u, f` the camera's right, up and forward axes, `D` the eye–target distance), so
    /// shadows fall down, to the left and towards the viewer, where they can be seen, as under a
    /// photographer's key light.
    pub fn key_light(camera: &Camera) -> Self {
        let to = camera.target - camera.eye;
        let d = to.length().max(f32::MIN_POSITIVE);
        let f = to.normalize_or(Vec3A::NEG_Z);
        let r = f.cross(camera.up).normalize_or(Vec3A::X);
        let u = r.cross(f);
        Light::point(camera.eye + (r * 0.8 + u + f * 0.35) * d, 1.0)
    }

    /// Irradiance scale.
    pub fn intensity(&self) -> f32 {
        match *self {
            Light::Point { intensity, .. } | Light::Directional { intensity, .. } => intensity,
        }
    }
}

/// What the renderer shades.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[non_exhaustive]
pub enum ShadeMode {
    /// Eye-light shading of the geometric normal, no shadow rays (ray casting only: "X").
    Eye,
    /// Smooth shading normals, the scene's lights (or the key light) and hard shadows ("Y").
    #[default]
    Full,
}

impl ShadeMode {
    /// Parses `eye` or `full`.
    pub fn parse(s: &str) -> crate::Result<Self> {
        match s {
            "eye" => Ok(ShadeMode::Eye),
            "full" => Ok(ShadeMode::Full),
            _ => Err(crate::Error::arg(
                "shade",
                format!("`{s}` is not a shading mode (expected eye or full)"),
            )),
        }
    }
}

/// Settings of the full shading mode.
#[derive(Clone, Debug, PartialEq)]
pub struct Shading {
    /// Lights; empty means the camera's [`Light::key_light`].
    pub lights: Vec<Light>,
    /// Ambient term `a`.
    pub ambient: f32,
}

impl Default for Shading {
    fn default() -> Self {
        Self {
            lights: Vec::new(),
            ambient: 0.15,
        }
    }
}

impl Shading {
    /// The lights for a frame seen by `camera`.
    pub(crate) fn lights_for(&self, camera: &Camera) -> Vec<Light> {
        if self.lights.is_empty() {
            vec![Light::key_light(camera)]
        } else {
            self.lights.clone()
        }
    }
}
