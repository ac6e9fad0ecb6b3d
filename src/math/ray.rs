use glam::Vec3A;

/// A ray `origin + t·dir`, `t ∈ [t_min, t_max]`. The direction need not be normalised; `t` is in
/// units of `dir`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Origin.
    pub origin: Vec3A,
    /// Direction (need not be normalised; `t` is in its units).
    pub dir: Vec3A,
    /// Near end of the range.
    pub t_min: f32,
    /// Far end of the range.
    pub t_max: f32,
}

impl Ray {
    /// A ray over `[0, +inf)`.
    pub fn new(origin: Vec3A, dir: Vec3A) -> Self {
        Self {
            origin,
            dir,
            t_min: 0.0,
            t_max: f32::INFINITY,
        }
    }

    /// The same ray over `[t_min, t_max]`.
    pub fn with_range(self, t_min: f32, t_max: f32) -> Self {
        Self {
            t_min,
            t_max,
            ..self
        }
    }

    /// True when origin and direction are finite, the direction is not zero and the range is not
    /// NaN. Invalid rays never hit anything.
    #[inline]
    pub fn is_valid(&self) -> bool {
        self.origin.is_finite()
            && self.dir.is_finite()
            && self.dir != Vec3A::ZERO
            && !self.t_min.is_nan()
            && !self.t_max.is_nan()
    }

    /// `1/dir` per component; a zero component (±0) gives ±inf, so its sign classifies the ray
    /// (Williams et al. 2005).
    #[inline]
    pub fn inv_dir(&self) -> Vec3A {
        Vec3A::ONE / self.dir
    }

    /// The point at distance `t`.
    #[inline]
    pub fn at(&self, t: f32) -> Vec3A {
        self.origin + self.dir * t
    }
}

/// A closest hit. `u`, `v` are the barycentric weights of vertices 1 and 2 (`p = (1-u-v)·v0 +
/// u·v1 + v·v2`). `tri` is the triangle's index in the frame, `mesh` its mesh's index.
///
/// **Tie rule**: when two triangles are hit at the same `t` (a ray through a shared edge or
/// vertex), the one with the smaller `tri` wins. Every structure applies it, so hits compare
/// ray by ray.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Distance along the ray, in units of its direction.
    pub t: f32,
    /// Triangle index in the frame.
    pub tri: u32,
    /// Mesh index in the scene.
    pub mesh: u32,
    /// Barycentric weight of the triangle's vertex 1.
    pub u: f32,
    /// Barycentric weight of the triangle's vertex 2.
    pub v: f32,
}

impl Hit {
    /// True when `self` should replace `other` as the closest hit (smaller `t`, ties broken by the
    /// smaller triangle index).
    #[inline]
    pub fn closer_than(&self, other: &Hit) -> bool {
        self.t < other.t || (self.t == other.t && self.tri < other.tri)
    }
}
