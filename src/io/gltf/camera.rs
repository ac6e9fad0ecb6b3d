//! The camera stage of the glTF loader: every drawn node with a perspective or orthographic
//! camera becomes a [`CameraNode`] (animated with its node, keyed at the scene's frame rate); the scene's camera
//! is the first of them in evaluation order, else one framing the animation's bounds.

use super::anim::GltfAnimation;
use crate::io::CameraNode;
use crate::math::Aabb;
use crate::scene::{Camera, CameraTrack, Scene};
use glam::{Vec3, Vec3A};

/// A camera's projection: a perspective vertical field of view (radians) or an orthographic
/// half height.
#[derive(Clone, Copy, Debug)]
enum Projection {
    Perspective(f32),
    Ortho(f32),
}

/// The drawn nodes with a camera, in evaluation order, with their projection: perspective
/// `yfov` (π/4 when the file's is not usable) or orthographic `ymag` (its magnitude; 1 when it
/// is zero or not finite). `xmag` is not used (the image's aspect ratio decides the width, as
/// for perspective cameras), nor are `znear`/`zfar` (rays start on the camera's plane and are
/// unbounded).
fn camera_nodes_projection(
    doc: &gltf::Document,
    anim: &GltfAnimation,
    drawn: &[bool],
) -> Vec<(u32, Projection)> {
    let all: Vec<gltf::Node> = doc.nodes().collect();
    anim.order
        .iter()
        .copied()
        .filter(|&i| drawn[i as usize])
        .filter_map(|i| {
            let cam = all[i as usize].camera()?;
            Some((
                i,
                match cam.projection() {
                    gltf::camera::Projection::Perspective(p) => Projection::Perspective(
                        Some(p.yfov())
                            .filter(|y| y.is_finite() && *y > 0.0 && *y < std::f32::consts::PI)
                            .unwrap_or(std::f32::consts::FRAC_PI_4),
                    ),
                    gltf::camera::Projection::Orthographic(o) => Projection::Ortho(
                        Some(o.ymag().abs())
                            .filter(|y| y.is_finite() && *y > 0.0)
                            .unwrap_or(1.0),
                    ),
                },
            ))
        })
        .collect()
}

/// A placeholder camera until the scene's bounds are known.
pub(super) fn placeholder() -> CameraTrack {
    CameraTrack::Fixed(Camera::framing(&Aabb::EMPTY, Vec3A::Z, 45.0))
}

/// The track of the camera on node `ci` with projection `proj`: keyed at `fps` over
/// `[0, duration]` when the node moves, else fixed.
fn track_of(
    anim: &GltfAnimation,
    ci: u32,
    proj: Projection,
    duration: f32,
    fps: f32,
) -> CameraTrack {
    let (yfov, ortho) = match proj {
        Projection::Perspective(y) => (y, None),
        Projection::Ortho(h) => (std::f32::consts::FRAC_PI_4, Some(h)),
    };
    let at = |t: f32| {
        let m = anim.node_world(t, ci);
        let eye = m.transform_point3(Vec3::ZERO);
        let fwd = m.transform_vector3(Vec3::NEG_Z).normalize_or(Vec3::NEG_Z);
        let up = m.transform_vector3(Vec3::Y).normalize_or(Vec3::Y);
        Camera {
            eye: eye.into(),
            target: (eye + fwd).into(),
            up: up.into(),
            vfov_deg: yfov.to_degrees(),
            ortho,
        }
    };
    if anim.node_animated(ci) && duration > 0.0 {
        let n = ((duration * fps).ceil() as usize).clamp(1, 100_000);
        CameraTrack::Keys(
            (0..=n)
                .map(|k| {
                    let t = duration * k as f32 / n as f32;
                    (t, at(t))
                })
                .collect(),
        )
    } else {
        CameraTrack::Fixed(at(0.0))
    }
}

/// Every camera node of the drawn scene with its track.
pub(super) fn camera_nodes(
    doc: &gltf::Document,
    anim: &GltfAnimation,
    drawn: &[bool],
    duration: f32,
    fps: f32,
) -> Vec<CameraNode> {
    let names: Vec<String> = doc
        .nodes()
        .map(|n| n.name().unwrap_or("").to_string())
        .collect();
    camera_nodes_projection(doc, anim, drawn)
        .into_iter()
        .map(|(node, proj)| CameraNode {
            node,
            name: names[node as usize].clone(),
            track: track_of(anim, node, proj, duration, fps),
        })
        .collect()
}

/// The scene's camera: the first camera node's track, or one framing the scene.
pub(super) fn camera_track(scene: &Scene, cameras: &[CameraNode]) -> CameraTrack {
    match cameras.first() {
        Some(c) => c.track.clone(),
        None => {
            let b = scene.animation_bounds(17);
            CameraTrack::Fixed(Camera::framing(&b, Vec3A::new(0.6, 0.4, 1.0), 40.0))
        }
    }
}
