//! Tight automatic framing: the pinhole camera, looking along a given direction, that sees every
//! vertex of a set of frames with the least distance (so the geometry fills the image), instead of
//! one that frames the bounding sphere (which on real characters leaves 75–96 % of the rays on the
//! background).
//!
//! In the camera's orthonormal frame `(r, u, f)` (right, up, forward) a point `p` with coordinates
//! `x = p·r, y = p·u, z = p·f` is inside the frustum of an eye `e` with half-angle tangents
//! `τ_w, τ_h` when `|x − e_x| ≤ τ_w (z − e_z)` and `|y − e_y| ≤ τ_h (z − e_z)`. For the left and
//! right planes that is `e_x − τ_w e_z ≥ A = max(x − τ_w z)` and `−e_x − τ_w e_z ≥ B =
//! max(−x − τ_w z)`: both tight at `e_x = (A − B)/2`, `e_z = −(A + B)/(2τ_w)`; likewise
//! `e_y = (C − D)/2`, `e_z = −(C + D)/(2τ_h)` for the top and bottom planes. The eye takes the
//! smaller (farther back) of the two `e_z`, which keeps both pairs satisfied, and stays centred
//! on the pair that is not tight. A margin shrinks both tangents, so the outermost vertex lies a
//! little inside the image edge. The fit is scale-free: a scene of 1e-4 fills the image like one
//! of 1e4. An orthographic camera (`τ = 0`) is fitted by its half height instead: centred on
//! the extents along `r` and `u`, its image plane a little before the nearest point.

use super::{Camera, CameraTrack, Scene};
use glam::Vec3A;

/// Share of each half-extent of the image left free around the fitted geometry.
pub const FIT_MARGIN: f32 = 0.04;

/// How the automatic camera is fitted to the animation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Fit {
    /// One fixed camera that sees every frame being rendered (the bounds over the clip).
    Clip,
    /// Each frame fitted on its own (the camera follows the geometry).
    Frame,
}

impl Fit {
    /// Parses `clip` or `frame`.
    pub fn parse(s: &str) -> crate::Result<Self> {
        match s {
            "clip" => Ok(Fit::Clip),
            "frame" => Ok(Fit::Frame),
            _ => Err(crate::Error::arg(
                "fit",
                format!("`{s}` is not a fit mode (expected clip or frame)"),
            )),
        }
    }
}

/// The extremes `A, B, C, D` of the derivation above, gathered over points.
#[derive(Clone, Copy, Debug)]
struct Extremes {
    a: f32,
    b: f32,
    c: f32,
    d: f32,
    /// Largest forward coordinate (for the target distance).
    z_max: f32,
    z_min: f32,
}

impl Extremes {
    const EMPTY: Self = Self {
        a: f32::NEG_INFINITY,
        b: f32::NEG_INFINITY,
        c: f32::NEG_INFINITY,
        d: f32::NEG_INFINITY,
        z_max: f32::NEG_INFINITY,
        z_min: f32::INFINITY,
    };

    fn is_empty(&self) -> bool {
        !self.a.is_finite()
    }

    fn merge(self, o: Self) -> Self {
        Self {
            a: self.a.max(o.a),
            b: self.b.max(o.b),
            c: self.c.max(o.c),
            d: self.d.max(o.d),
            z_max: self.z_max.max(o.z_max),
            z_min: self.z_min.min(o.z_min),
        }
    }
}

/// The camera frame and tangents a fit works in.
#[derive(Clone, Copy, Debug)]
struct View {
    r: Vec3A,
    u: Vec3A,
    f: Vec3A,
    tw: f32,
    th: f32,
    /// An orthographic camera (`tw = th = 0`: the extremes are the half extents).
    ortho: bool,
    aspect: f32,
}

impl View {
    /// The frame of `like` (its viewing direction and up vector) for an image of `aspect`.
    fn of(like: &Camera, aspect: f32) -> Self {
        let f = (like.target - like.eye).normalize_or(Vec3A::NEG_Z);
        let r = f.cross(like.up).normalize_or(Vec3A::X);
        let u = r.cross(f);
        let ortho = like.ortho.is_some();
        let th = if ortho {
            0.0
        } else {
            (like.vfov_deg.to_radians() * 0.5).tan() * (1.0 - FIT_MARGIN)
        };
        Self {
            r,
            u,
            f,
            tw: th * aspect,
            th,
            ortho,
            aspect,
        }
    }

    fn extremes(&self, points: &[Vec3A]) -> Extremes {
        points
            .iter()
            .filter(|p| p.is_finite())
            .fold(Extremes::EMPTY, |e, &p| {
                let (x, y, z) = (p.dot(self.r), p.dot(self.u), p.dot(self.f));
                Extremes {
                    a: e.a.max(x - self.tw * z),
                    b: e.b.max(-x - self.tw * z),
                    c: e.c.max(y - self.th * z),
                    d: e.d.max(-y - self.th * z),
                    z_max: e.z_max.max(z),
                    z_min: e.z_min.min(z),
                }
            })
    }

    /// The tight camera for `e` (see the module docs), keeping `like`'s field of view and up.
    fn camera(&self, e: &Extremes, like: &Camera) -> Option<Camera> {
        if self.ortho && !e.is_empty() {
            return self.ortho_camera(e, like);
        }
        if e.is_empty() || !(self.tw > 0.0 && self.th > 0.0) {
            return None;
        }
        let ex = (e.a - e.b) * 0.5;
        let ey = (e.c - e.d) * 0.5;
        let ez = (-(e.a + e.b) / (2.0 * self.tw)).min(-(e.c + e.d) / (2.0 * self.th));
        let eye = self.r * ex + self.u * ey + self.f * ez;
        // Aim at the middle of the geometry's depth range; a flat set (all z equal) still gets a
        // target one unit ahead.
        let depth = ((e.z_min + e.z_max) * 0.5 - ez).max(f32::MIN_POSITIVE);
        let cam = Camera {
            eye,
            target: eye + self.f * depth,
            up: self.u,
            vfov_deg: like.vfov_deg,
            ortho: None,
        };
        (cam.eye.is_finite() && cam.target.is_finite() && cam.target != cam.eye).then_some(cam)
    }

    /// The tight orthographic camera for `e` (gathered with `τ = 0`, so `A, B, C, D` are the
    /// extents along `±r, ±u`): centred on them, with the half height that fits both axes
    /// within the margin, and the image plane a little before the nearest point.
    fn ortho_camera(&self, e: &Extremes, like: &Camera) -> Option<Camera> {
        let (ex, ey) = ((e.a - e.b) * 0.5, (e.c - e.d) * 0.5);
        let (hx, hy) = ((e.a + e.b) * 0.5, (e.c + e.d) * 0.5);
        let h = hy.max(hx / self.aspect.max(f32::MIN_POSITIVE)) / (1.0 - FIT_MARGIN);
        let h = h.max(1e-6 * (ex.abs() + ey.abs()).max(1.0));
        let depth = e.z_max - e.z_min;
        let ez = e.z_min - (0.05 * depth).max(1e-3 * h.max(e.z_min.abs()));
        let eye = self.r * ex + self.u * ey + self.f * ez;
        let cam = Camera {
            eye,
            target: eye + self.f * (0.5 * depth + e.z_min - ez),
            up: self.u,
            vfov_deg: like.vfov_deg,
            ortho: Some(h),
        };
        (cam.eye.is_finite() && cam.target.is_finite() && cam.target != cam.eye && h.is_finite())
            .then_some(cam)
    }
}

impl Camera {
    /// The camera looking along `like`'s direction (with its up vector and field of view) that
    /// sees every finite point of `points` on an image of width/height `aspect`, as close as it
    /// can (see the module docs); `None` when no point is finite.
    pub fn fit_points(like: &Camera, points: &[Vec3A], aspect: f32) -> Option<Camera> {
        let v = View::of(like, aspect);
        v.camera(&v.extremes(points), like)
    }
}

/// The automatic camera of `scene` for the given frames and image size: the scene's current camera
/// direction, up vector and field of view, moved so the geometry of those frames fills the image
/// ([`Fit::Clip`]: one camera over all of them; [`Fit::Frame`]: one key per frame). Frames whose
/// geometry has no finite vertex keep the scene's camera.
pub fn fit_camera(scene: &Scene, frames: &[u32], width: u32, height: u32, fit: Fit) -> CameraTrack {
    let aspect = width.max(1) as f32 / height.max(1) as f32;
    let t0 = frames
        .first()
        .map_or(scene.time_range.0, |&f| scene.frame_time(f));
    let like = scene.camera.at(t0);
    let view = View::of(&like, aspect);
    let mut frame = scene.frame();
    let mut all = Extremes::EMPTY;
    let mut keys = Vec::with_capacity(if fit == Fit::Frame { frames.len() } else { 0 });
    for &f in frames {
        let t = scene.frame_time(f);
        scene.evaluate(t, &mut frame);
        let e = view.extremes(frame.positions());
        match fit {
            Fit::Clip => all = all.merge(e),
            Fit::Frame => {
                let here = scene.camera.at(t);
                let v = View::of(&here, aspect);
                let cam = v.camera(&v.extremes(frame.positions()), &here);
                keys.push((t, cam.unwrap_or(here)));
            }
        }
    }
    match fit {
        Fit::Clip => CameraTrack::Fixed(view.camera(&all, &like).unwrap_or(like)),
        Fit::Frame if keys.len() == 1 => CameraTrack::Fixed(keys[0].1),
        Fit::Frame if keys.is_empty() => scene.camera.clone(),
        Fit::Frame => {
            keys.sort_by(|a, b| a.0.total_cmp(&b.0));
            keys.dedup_by(|a, b| a.0 == b.0);
            CameraTrack::Keys(keys)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn project(cam: &Camera, p: Vec3A, aspect: f32) -> (f32, f32) {
        let f = (cam.target - cam.eye).normalize();
        let r = f.cross(cam.up).normalize();
        let u = r.cross(f);
        let d = p - cam.eye;
        let th = (cam.vfov_deg.to_radians() * 0.5).tan();
        let z = d.dot(f);
        (d.dot(r) / (z * th * aspect), d.dot(u) / (z * th))
    }

    /// Every point lands inside the image, and the extreme ones touch the margin on at least one
    /// axis (the fit is tight), for boxes of very different scales and aspect ratios.
    #[test]
    fn fit_is_inside_and_tight() {
        let like = Camera {
            eye: Vec3A::new(3.0, 2.0, 5.0),
            target: Vec3A::ZERO,
            up: Vec3A::Y,
            vfov_deg: 40.0,
            ortho: None,
        };
        for &(scale, aspect) in &[(1.0f32, 1.0f32), (1e-4, 1.0), (1e4, 2.0), (3.0, 0.5)] {
            let mut pts = Vec::new();
            for i in 0..8 {
                pts.push(
                    Vec3A::new(
                        if i & 1 == 0 { -1.0 } else { 2.0 },
                        if i & 2 == 0 { -0.5 } else { 0.25 },
                        if i & 4 == 0 { -3.0 } else { 1.0 },
                    ) * scale
                        + Vec3A::splat(7.0 * scale),
                );
            }
            let cam = Camera::fit_points(&like, &pts, aspect).unwrap();
            let mut max = (0.0f32, 0.0f32);
            for &p in &pts {
                let (x, y) = project(&cam, p, aspect);
                assert!(x.abs() <= 1.0 - FIT_MARGIN + 1e-4, "x {x} scale {scale}");
                assert!(y.abs() <= 1.0 - FIT_MARGIN + 1e-4, "y {y} scale {scale}");
                max = (max.0.max(x.abs()), max.1.max(y.abs()));
            }
            let tight = (max.0 - (1.0 - FIT_MARGIN))
                .abs()
                .min((max.1 - (1.0 - FIT_MARGIN)).abs());
            assert!(tight < 1e-3, "not tight: {max:?} at scale {scale}");
        }
    }

    /// An orthographic fit keeps the direction, puts every point inside the image (and one
    /// axis at the margin) and the image plane before every point.
    #[test]
    fn ortho_fit_is_inside_and_tight() {
        let like = Camera {
            eye: Vec3A::new(3.0, 2.0, 5.0),
            target: Vec3A::ZERO,
            up: Vec3A::Y,
            vfov_deg: 40.0,
            ortho: Some(1.0),
        };
        let pts: Vec<Vec3A> = (0..8)
            .map(|i| Vec3A::new((i & 1) as f32 * 4.0, (i & 2) as f32, (i & 4) as f32 - 9.0))
            .collect();
        for aspect in [1.0f32, 0.5, 3.0] {
            let cam = Camera::fit_points(&like, &pts, aspect).unwrap();
            let h = cam.ortho.unwrap();
            let f = (cam.target - cam.eye).normalize();
            let r = f.cross(cam.up).normalize();
            let u = r.cross(f);
            let mut max = (0.0f32, 0.0f32);
            for &p in &pts {
                let d = p - cam.eye;
                assert!(d.dot(f) > 0.0, "the image plane is before {p}");
                let (x, y) = (d.dot(r) / (h * aspect), d.dot(u) / h);
                assert!(x.abs() <= 1.0 - FIT_MARGIN + 1e-4 && y.abs() <= 1.0 - FIT_MARGIN + 1e-4);
                max = (max.0.max(x.abs()), max.1.max(y.abs()));
            }
            assert!(
                (max.0.max(max.1) - (1.0 - FIT_MARGIN)).abs() < 1e-3,
                "{max:?}"
            );
        }
    }

    /// Non-finite points are ignored; no finite point gives no camera.
    #[test]
    fn non_finite_points_are_ignored() {
        let like = Camera {
            eye: Vec3A::Z * 5.0,
            target: Vec3A::ZERO,
            up: Vec3A::Y,
            vfov_deg: 45.0,
            ortho: None,
        };
        assert!(Camera::fit_points(&like, &[Vec3A::NAN], 1.0).is_none());
        let a = Camera::fit_points(&like, &[Vec3A::ZERO, Vec3A::ONE], 1.0).unwrap();
        let b =
            Camera::fit_points(&like, &[Vec3A::ZERO, Vec3A::INFINITY, Vec3A::ONE], 1.0).unwrap();
        assert_eq!(a, b);
    }
}
