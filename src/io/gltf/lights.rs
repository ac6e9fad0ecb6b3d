//! The light stage of the glTF loader: `KHR_lights_punctual` lights on the drawn nodes, each
//! following its node (keyed like cameras), with the scene's exposure applied (see
//! [`crate::scene::PunctualLight`]). Light indices are checked here, not by the `gltf` crate's
//! accessors (which unwrap).

use super::anim::GltfAnimation;
use crate::math::Aabb;
use crate::scene::{PunctualKind, PunctualLight, PunctualSource};
use glam::{Vec3, Vec3A};

/// The lights of the drawn nodes, keyed at `fps` over `[0, duration]` when their node moves.
pub(super) fn read_lights(
    doc: &gltf::Document,
    anim: &GltfAnimation,
    drawn: &[bool],
    (duration, fps): (f32, f32),
    bounds: &Aabb,
    warnings: &mut Vec<String>,
) -> Vec<PunctualLight> {
    let Some(lights) = doc.lights() else {
        return Vec::new();
    };
    let lights: Vec<_> = lights.collect();
    let mut out = Vec::new();
    for &ni in &anim.order {
        let Some(node) = doc.as_json().nodes.get(ni as usize) else {
            continue;
        };
        let Some(li) = node
            .extensions
            .as_ref()
            .and_then(|e| e.khr_lights_punctual.as_ref())
            .map(|l| l.light.value())
        else {
            continue;
        };
        if !drawn[ni as usize] {
            continue;
        }
        let Some(l) = lights.get(li) else {
            warnings.push(format!("node {ni}: light {li} out of range, skipped"));
            continue;
        };
        let fin = |x: f32, d: f32| if x.is_finite() { x } else { d };
        let kind = match l.kind() {
            gltf::khr_lights_punctual::Kind::Point => PunctualKind::Point,
            gltf::khr_lights_punctual::Kind::Directional => PunctualKind::Directional,
            gltf::khr_lights_punctual::Kind::Spot {
                inner_cone_angle,
                outer_cone_angle,
            } => {
                let outer = fin(outer_cone_angle, std::f32::consts::FRAC_PI_4);
                PunctualKind::Spot {
                    cos_inner: fin(inner_cone_angle, 0.0).min(outer).cos(),
                    cos_outer: outer.cos(),
                }
            }
        };
        let at = |t: f32| {
            let m = anim.node_world(t, ni);
            let p: Vec3A = m.transform_point3(Vec3::ZERO).into();
            let d: Vec3A = m
                .transform_vector3(Vec3::NEG_Z)
                .normalize_or(Vec3::NEG_Z)
                .into();
            (t, p, d)
        };
        let keys = if anim.node_animated(ni) && duration > 0.0 {
            let n = ((duration * fps).ceil() as usize).clamp(1, 100_000);
            (0..=n)
                .map(|k| at(duration * k as f32 / n as f32))
                .collect()
        } else {
            vec![at(0.0)]
        };
        out.push(PunctualLight {
            name: l.name().unwrap_or("").to_string(),
            source: PunctualSource {
                kind,
                color: l.color().map(|c| fin(c, 1.0).max(0.0)),
                intensity: fin(l.intensity(), 1.0).max(0.0),
                range: l.range().filter(|r| r.is_finite() && *r > 0.0),
            },
            keys,
        });
    }
    expose(&mut out, bounds);
    out
}

/// Scales every light so that the brightest one's irradiance at the centre of `bounds` (at the
/// first key) is 1.
fn expose(lights: &mut [PunctualLight], bounds: &Aabb) {
    let c = if bounds.is_valid() {
        bounds.center()
    } else {
        Vec3A::ZERO
    };
    let brightest = lights
        .iter()
        .map(|l| {
            let (p, d) = l.at(f32::NEG_INFINITY);
            let mut probe = l.source;
            // The cone is ignored for the exposure: a spot aimed off the centre still sets it.
            if let PunctualKind::Spot { .. } = probe.kind {
                probe.kind = PunctualKind::Point;
            }
            let e = probe.irradiance(p, d, c);
            e[0].max(e[1]).max(e[2])
        })
        .fold(0.0f32, f32::max);
    if brightest > 0.0 && brightest.is_finite() {
        for l in lights {
            l.source.intensity /= brightest;
        }
    }
}
