//! The camera stage of the glTF loader: the first perspective camera of the drawn nodes (in
//! evaluation order), animated with its node (keyed at the scene's frame rate), else a camera
//! framing the animation's bounds.

use super::anim::GltfAnimation;
use crate::math::Aabb;
use crate::scene::{Camera, CameraTrack, Scene};
use glam::{Vec3, Vec3A};

/// The first drawn node with a perspective camera.
pub(super) fn camera_node(
    doc: &gltf::Document,
    anim: &GltfAnimation,
    drawn: &[bool],
) -> Option<u32> {
    let all: Vec<gltf::Node> = doc.nodes().collect();
    anim.order.iter().copied().find(|&i| {
        drawn[i as usize]
            && all[i as usize]
                .camera()
                .is_some_and(|c| matches!(c.projection(), gltf::camera::Projection::Perspective(_)))
    })
}

/// A placeholder camera until the scene's bounds are known.
pub(super) fn placeholder() -> CameraTrack {
    CameraTrack::Fixed(Camera::framing(&Aabb::EMPTY, Vec3A::Z, 45.0))
}

/// The camera track of node `cam_node`, or one framing the scene when there is none.
pub(super) fn camera_track(
    doc: &gltf::Document,
    anim: &GltfAnimation,
    scene: &Scene,
    cam_node: Option<u32>,
    duration: f32,
) -> CameraTrack {
    let Some(ci) = cam_node else {
        let b = scene.animation_bounds(17);
        return CameraTrack::Fixed(Camera::framing(&b, Vec3A::new(0.6, 0.4, 1.0), 40.0));
    };
    let yfov = doc
        .nodes()
        .nth(ci as usize)
        .and_then(|n| n.camera())
        .and_then(|c| match c.projection() {
            gltf::camera::Projection::Perspective(p) => Some(p.yfov()),
            _ => None,
        })
        .filter(|y| y.is_finite() && *y > 0.0 && *y < std::f32::consts::PI)
        .unwrap_or(std::f32::consts::FRAC_PI_4);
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
        }
    };
    if anim.node_animated(ci) && duration > 0.0 {
        let fps = scene.fps;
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
