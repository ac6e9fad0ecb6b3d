//! Lights of a scene file (glTF `KHR_lights_punctual`): point, spot and directional lights,
//! each following its node over time (keyed at the scene's frame rate when the node moves).
//!
//! Units follow the extension: point and spot intensities are candela with inverse-square
//! falloff `E = I / d²` (and the extension's range window `clamp(1 − (d/range)⁴, 0, 1)²`), spot
//! cones blend smoothly between `cos(outer)` and `cos(inner)`, directional intensities are lux.
//! Since the renderer has no camera exposure, the loader scales every light by one exposure
//! (stored in [`PunctualLight::intensity`]): the brightest light's irradiance at the centre of
//! the scene's bounds at the start of the animation becomes 1.

use glam::Vec3A;

/// The kind of a file light.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum PunctualKind {
    /// Emits in every direction from its position.
    Point,
    /// Emits a cone along its direction: full inside `cos_inner`, none outside `cos_outer`.
    Spot {
        /// Cosine of the inner cone angle.
        cos_inner: f32,
        /// Cosine of the outer cone angle.
        cos_outer: f32,
    },
    /// Parallel light along its direction.
    Directional,
}

/// What a file light emits (the part that does not move).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PunctualSource {
    /// Point, spot or directional.
    pub kind: PunctualKind,
    /// Linear RGB colour.
    pub color: [f32; 3],
    /// Intensity times the scene's exposure (see the module docs).
    pub intensity: f32,
    /// Range of a point or spot light (`None`: unlimited).
    pub range: Option<f32>,
}

/// A file light over time.
#[derive(Clone, Debug, PartialEq)]
pub struct PunctualLight {
    /// Name from the file (may be empty).
    pub name: String,
    /// What it emits.
    pub source: PunctualSource,
    /// `(time, position, direction)` keys, increasing in time (one key: fixed); the direction
    /// is the node's −Z axis, unit.
    pub keys: Vec<(f32, Vec3A, Vec3A)>,
}

impl PunctualLight {
    /// Position and unit direction at time `t` (linear between keys, clamped outside).
    pub fn at(&self, t: f32) -> (Vec3A, Vec3A) {
        let Some(&(_, p0, d0)) = self.keys.first() else {
            return (Vec3A::ZERO, Vec3A::NEG_Z);
        };
        let i = self.keys.partition_point(|k| k.0 <= t);
        if i == 0 || !t.is_finite() {
            return (p0, d0);
        }
        if i >= self.keys.len() {
            let k = self.keys[self.keys.len() - 1];
            return (k.1, k.2);
        }
        let ((t0, pa, da), (t1, pb, db)) = (self.keys[i - 1], self.keys[i]);
        let s = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
        (pa.lerp(pb, s), da.lerp(db, s).normalize_or(da))
    }
}

impl PunctualSource {
    /// True for a directional light.
    pub fn is_directional(&self) -> bool {
        self.kind == PunctualKind::Directional
    }

    /// The irradiance scale (colour × intensity × falloff × cone) at point `p` when the light
    /// is at `pos` shining along `dir`, before the cosine term.
    pub fn irradiance(&self, pos: Vec3A, dir: Vec3A, p: Vec3A) -> [f32; 3] {
        let k = match self.kind {
            PunctualKind::Directional => self.intensity,
            PunctualKind::Point | PunctualKind::Spot { .. } => {
                let d2 = (p - pos).length_squared().max(1e-12);
                let window = self.range.filter(|r| *r > 0.0).map_or(1.0, |r| {
                    let x = d2 * d2 / (r * r * r * r);
                    (1.0 - x).clamp(0.0, 1.0).powi(2)
                });
                let cone = match self.kind {
                    PunctualKind::Spot {
                        cos_inner,
                        cos_outer,
                    } => {
                        let c = dir.dot((p - pos).normalize_or_zero());
                        let w = (cos_inner - cos_outer).max(1e-6);
                        ((c - cos_outer) / w).clamp(0.0, 1.0).powi(2)
                    }
                    _ => 1.0,
                };
                self.intensity * window * cone / d2
            }
        };
        self.color.map(|c| c * k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Inverse-square falloff, the spot cone (full inside, none outside), the range window and
    /// linear keys.
    #[test]
    fn falloff_cone_range_and_keys() {
        let track = PunctualLight {
            name: String::new(),
            source: PunctualSource {
                kind: PunctualKind::Point,
                color: [1.0, 0.5, 0.0],
                intensity: 4.0,
                range: None,
            },
            keys: vec![
                (0.0, Vec3A::ZERO, Vec3A::NEG_Z),
                (1.0, Vec3A::X, Vec3A::NEG_Z),
            ],
        };
        assert_eq!(track.at(0.5).0, Vec3A::new(0.5, 0.0, 0.0));
        assert_eq!(track.at(7.0).0, Vec3A::X);
        let mut l = track.source;
        assert_eq!(
            l.irradiance(Vec3A::ZERO, Vec3A::NEG_Z, Vec3A::new(0.0, 0.0, -2.0)),
            [1.0, 0.5, 0.0]
        );
        l.kind = PunctualKind::Spot {
            cos_inner: 0.9,
            cos_outer: 0.8,
        };
        let on = l.irradiance(Vec3A::ZERO, Vec3A::NEG_Z, Vec3A::new(0.0, 0.0, -2.0));
        let off = l.irradiance(Vec3A::ZERO, Vec3A::NEG_Z, Vec3A::new(2.0, 0.0, -0.1));
        assert_eq!((on[0], off[0]), (1.0, 0.0));
        l.range = Some(1.0);
        assert_eq!(
            l.irradiance(Vec3A::ZERO, Vec3A::NEG_Z, Vec3A::new(0.0, 0.0, -2.0))[0],
            0.0
        );
    }
}
