//! Lights and the shading model of the full mode ("Y" in the lecture notes' X/Y frame rates:
//! ray casting plus shading and hard shadows).
//!
//! Radiance at a hit with albedo `ρ`, shading normal `n` (turned to face the viewer) and lights
//! `l` of intensity `I_l` in direction `ℓ_l` (unit, towards the light):
//! `L = ρ · (a + Σ_l V_l · I_l · max(0, n·ℓ_l)) + E`, with the material's emission `E` (its
//! base colour `ρ` from [`crate::scene::Appearance::base_color`]), ambient `a` and visibility `V_l ∈ {0, 1}`
//! from one shadow ray per light. A light on the far side of the triangle's plane (seen from the
//! viewer's side) contributes nothing and needs no shadow ray.

use crate::scene::{Camera, PunctualSource, Scene};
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
    /// A file light (`KHR_lights_punctual`) at one instant: colour, inverse-square falloff,
    /// spot cone (see [`crate::scene::PunctualLight`]).
    Punctual {
        /// World-space position (unused by directional lights).
        position: Vec3A,
        /// Unit direction the light shines along.
        direction: Vec3A,
        /// What it emits.
        source: PunctualSource,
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

    /// The position shadow rays start from (a common tile origin), or `None` for lights whose
    /// rays are parallel (directional).
    pub fn origin(&self) -> Option<Vec3A> {
        match *self {
            Light::Point { position, .. } => Some(position),
            Light::Punctual {
                position, source, ..
            } if !source.is_directional() => Some(position),
            _ => None,
        }
    }

    /// The direction parallel shadow rays travel (directional lights; unit or not).
    pub fn direction(&self) -> Vec3A {
        match *self {
            Light::Directional { direction, .. } | Light::Punctual { direction, .. } => direction,
            Light::Point { .. } => Vec3A::NEG_Y,
        }
    }

    /// The irradiance scale (RGB) the light gives point `p`, before the cosine term.
    pub fn irradiance(&self, p: Vec3A) -> [f32; 3] {
        match *self {
            Light::Point { intensity, .. } | Light::Directional { intensity, .. } => [intensity; 3],
            Light::Punctual {
                position,
                direction,
                source,
            } => source.irradiance(position, direction, p),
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
    /// Lights; empty means the scene's file lights, or without them the camera's
    /// [`Light::key_light`].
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
    /// The lights of a frame of `scene` at time `t` seen by `camera`: these settings' lights,
    /// else the scene's file lights at `t` (the first [`super::MAX_LIGHTS`]), else the key light.
    pub(crate) fn lights_for(&self, scene: &Scene, t: f32, camera: &Camera) -> Vec<Light> {
        if !self.lights.is_empty() {
            return self.lights.clone();
        }
        if !scene.lights().is_empty() {
            return scene
                .lights()
                .iter()
                .take(super::MAX_LIGHTS)
                .map(|l| {
                    let (position, direction) = l.at(t);
                    Light::Punctual {
                        position,
                        direction,
                        source: l.source,
                    }
                })
                .collect();
        }
        vec![Light::key_light(camera)]
    }
}
