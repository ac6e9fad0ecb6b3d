use crate::math::Aabb;
use glam::Vec3A;

/// A camera: eye, look-at target, up vector, and either a pinhole's vertical field of view
/// (degrees) or, with `ortho`, an orthographic projection. The aspect ratio comes from the image
/// size at render time.
///
/// **Orthographic** (`ortho = Some(h)`, glTF's `orthographic` camera with `ymag = h`): every
/// ray has the view direction, and the rays' origins lie on the plane through the eye
/// perpendicular to it, covering `2h` vertically and `2h·aspect` horizontally. Such rays are
/// parallel with distinct origins, so the renderer traces them as 4-ray packets through
/// [`Accel::intersect4`](crate::Accel::intersect4) rather than as a tile with a common origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Eye position (the centre of the image plane for an orthographic camera).
    pub eye: Vec3A,
    /// The point looked at.
    pub target: Vec3A,
    /// Up direction (need not be orthogonal to the view).
    pub up: Vec3A,
    /// Vertical field of view in degrees (perspective cameras).
    pub vfov_deg: f32,
    /// `Some(h)`: an orthographic camera whose image covers `2h` vertically (world units);
    /// `vfov_deg` is then unused.
    pub ortho: Option<f32>,
}

/// The camera's orthonormal frame and image-plane scale for one image size.
#[derive(Clone, Copy, Debug)]
pub struct CameraBasis {
    /// Eye position.
    pub eye: Vec3A,
    /// Direction through the image centre (unit).
    pub forward: Vec3A,
    /// Image-plane step per pixel to the right.
    pub du: Vec3A,
    /// Image-plane step per pixel downwards.
    pub dv: Vec3A,
    /// Direction through the top-left pixel corner (perspective), or the offset from the eye to
    /// the top-left pixel corner's ray origin (orthographic).
    pub corner: Vec3A,
    /// True for an orthographic camera: rays of direction `forward` from per-pixel origins.
    pub ortho: bool,
}

impl Camera {
    /// A camera that frames `bounds` from the given direction (`from`, relative to the centre).
    pub fn framing(bounds: &Aabb, from: Vec3A, vfov_deg: f32) -> Self {
        let c = if bounds.is_valid() {
            bounds.center()
        } else {
            Vec3A::ZERO
        };
        let r = if bounds.is_valid() {
            // Any positive size is framed (tiny scenes are not shrunk to a speck); a point gets a
            // radius relative to its position.
            let r = bounds.extent().length() * 0.5;
            if r > 0.0 && r.is_finite() {
                r
            } else {
                (c.abs().max_element() * 1e-3).max(1e-3)
            }
        } else {
            1.0
        };
        let dist = r / (vfov_deg.to_radians() * 0.5).sin();
        let dir = from.normalize_or(Vec3A::Z);
        let up = if dir.y.abs() > 0.99 {
            Vec3A::Z
        } else {
            Vec3A::Y
        };
        Self {
            eye: c + dir * dist * 1.05,
            target: c,
            up,
            vfov_deg,
            ortho: None,
        }
    }

    /// Parses `eye=X,Y,Z,target=X,Y,Z[,up=X,Y,Z][,fov=DEG|,ortho=HALF_HEIGHT]` (the CLI's
    /// `--camera`): up defaults to +Y, the vertical field of view to 40°; `ortho=H` makes an
    /// orthographic camera whose image covers `2H` vertically. The eye must differ from the
    /// target, the up vector must not be parallel to the view, the field of view lies in
    /// (0, 180) and the half height is positive.
    pub fn parse(s: &str) -> crate::Result<Self> {
        let bad = |m: String| crate::Error::arg("camera", m);
        let toks: Vec<&str> = s.split(',').map(str::trim).collect();
        let (mut eye, mut target, mut up, mut fov) = (None, None, Vec3A::Y, 40.0f32);
        let mut ortho = None;
        let mut i = 0;
        while i < toks.len() {
            let (key, first) = toks[i]
                .split_once('=')
                .ok_or_else(|| bad(format!("`{}`: expected KEY=VALUE", toks[i])))?;
            let num = |t: &str| {
                t.parse::<f32>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| bad(format!("`{t}` in {key}= is not a finite number")))
            };
            let vec3 = |i: usize| -> crate::Result<Vec3A> {
                let (y, z) = (toks.get(i + 1), toks.get(i + 2));
                match (y, z) {
                    (Some(y), Some(z)) => Ok(Vec3A::new(num(first)?, num(y)?, num(z)?)),
                    _ => Err(bad(format!("{key}= needs three numbers X,Y,Z"))),
                }
            };
            match key {
                "eye" => eye = Some(vec3(i)?),
                "target" => target = Some(vec3(i)?),
                "up" => up = vec3(i)?,
                "fov" => {
                    fov = num(first)?;
                    i += 1;
                    continue;
                }
                "ortho" => {
                    ortho = Some(num(first)?);
                    i += 1;
                    continue;
                }
                _ => {
                    return Err(bad(format!(
                        "unknown key `{key}` (eye, target, up, fov, ortho)"
                    )))
                }
            }
            i += 3;
        }
        let (Some(eye), Some(target)) = (eye, target) else {
            return Err(bad("eye=X,Y,Z and target=X,Y,Z are required".into()));
        };
        let f = target - eye;
        if f.length_squared() == 0.0 || !f.is_finite() {
            return Err(bad("eye and target are the same point".into()));
        }
        if f.normalize().cross(up.normalize_or_zero()).length() < 1e-6 {
            return Err(bad("up is parallel to the view direction (or zero)".into()));
        }
        if !(fov > 0.0 && fov < 180.0) {
            return Err(bad(format!("fov={fov} is outside (0, 180) degrees")));
        }
        if let Some(h) = ortho.filter(|&h| h <= 0.0) {
            return Err(bad(format!("ortho={h} is not a positive half height")));
        }
        Ok(Self {
            eye,
            target,
            up,
            vfov_deg: fov,
            ortho,
        })
    }

    /// The frame for a `width × height` image. Perspective: the ray of pixel `(x, y)` starts
    /// at the eye with direction `corner + (x + 0.5)·du + (y + 0.5)·dv` (not normalised; t is
    /// in those units). Orthographic: it starts at `eye + corner + (x + 0.5)·du + (y + 0.5)·dv`
    /// with the unit direction `forward`.
    pub fn basis(&self, width: u32, height: u32) -> CameraBasis {
        let forward = (self.target - self.eye).normalize_or(Vec3A::NEG_Z);
        let right = forward.cross(self.up).normalize_or(Vec3A::X);
        let up = right.cross(forward);
        let aspect = width as f32 / height.max(1) as f32;
        let half_h = match self.ortho {
            Some(h) => h,
            None => (self.vfov_deg.to_radians() * 0.5).tan(),
        };
        let half_w = half_h * aspect;
        let du = right * (2.0 * half_w / width.max(1) as f32);
        let dv = -up * (2.0 * half_h / height.max(1) as f32);
        let corner = -right * half_w + up * half_h;
        CameraBasis {
            eye: self.eye,
            forward,
            du,
            dv,
            corner: if self.ortho.is_some() {
                corner
            } else {
                forward + corner
            },
            ortho: self.ortho.is_some(),
        }
    }
}

impl CameraBasis {
    /// Direction of the ray through the centre of pixel `(x, y)`.
    #[inline]
    pub fn dir(&self, x: u32, y: u32) -> Vec3A {
        if self.ortho {
            self.forward
        } else {
            self.column(x) + self.row(y)
        }
    }

    /// The part of a perspective [`CameraBasis::dir`] that depends on the column `x`:
    /// `dir(x, y) = column(x) + row(y)`, bit for bit (the sum `dir` evaluates, in its order), so
    /// a tile's directions cost one addition each once its columns are made.
    #[inline]
    pub(crate) fn column(&self, x: u32) -> Vec3A {
        self.corner + self.du * (x as f32 + 0.5)
    }

    /// The part of a perspective [`CameraBasis::dir`] that depends on the row `y`.
    #[inline]
    pub(crate) fn row(&self, y: u32) -> Vec3A {
        self.dv * (y as f32 + 0.5)
    }

    /// Origin of the ray through the centre of pixel `(x, y)`: the eye, or for an orthographic
    /// camera the pixel's point on the image plane.
    #[inline]
    pub fn origin(&self, x: u32, y: u32) -> Vec3A {
        if self.ortho {
            self.eye + self.corner + self.du * (x as f32 + 0.5) + self.dv * (y as f32 + 0.5)
        } else {
            self.eye
        }
    }
}

/// A camera over time: one fixed camera or keyed cameras interpolated linearly.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum CameraTrack {
    /// One camera for every time.
    Fixed(Camera),
    /// Keyed cameras `(time, camera)`, sorted by time, interpolated between keys.
    Keys(Vec<(f32, Camera)>),
}

impl CameraTrack {
    /// The camera at time `t`.
    pub fn at(&self, t: f32) -> Camera {
        match self {
            CameraTrack::Fixed(c) => *c,
            CameraTrack::Keys(keys) => {
                let Some(first) = keys.first() else {
                    return Camera::framing(&Aabb::EMPTY, Vec3A::Z, 45.0);
                };
                let i = keys.partition_point(|k| k.0 <= t);
                if i == 0 || !t.is_finite() {
                    return first.1;
                }
                if i >= keys.len() {
                    return keys[keys.len() - 1].1;
                }
                let ((t0, a), (t1, b)) = (keys[i - 1], keys[i]);
                let s = (t - t0) / (t1 - t0);
                Camera {
                    eye: a.eye.lerp(b.eye, s),
                    target: a.target.lerp(b.target, s),
                    up: a.up.lerp(b.up, s),
                    vfov_deg: a.vfov_deg + (b.vfov_deg - a.vfov_deg) * s,
                    ortho: match (a.ortho, b.ortho) {
                        (Some(x), Some(y)) => Some(x + (y - x) * s),
                        (o, _) => o,
                    },
                }
            }
        }
    }
}
