use glam::Vec3A;

/// An axis-aligned box. `Aabb::EMPTY` has `min = +inf, max = -inf`, so growing it by a point
/// gives the point's box. NaN coordinates are ignored by [`Aabb::grow`] (`f32::min` is minNum).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    /// Lower corner.
    pub min: Vec3A,
    /// Upper corner.
    pub max: Vec3A,
}

impl Default for Aabb {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl Aabb {
    /// The empty box (neutral element of [`Aabb::union`]).
    pub const EMPTY: Aabb = Aabb {
        min: Vec3A::splat(f32::INFINITY),
        max: Vec3A::splat(f32::NEG_INFINITY),
    };

    /// The box spanning `min..=max`.
    pub fn new(min: Vec3A, max: Vec3A) -> Self {
        Self { min, max }
    }

    /// The smallest box holding all `points` (empty for none).
    pub fn from_points(points: impl IntoIterator<Item = Vec3A>) -> Self {
        points.into_iter().fold(Self::EMPTY, |b, p| b.grow(p))
    }

    /// This box grown to hold `p`.
    #[inline]
    pub fn grow(self, p: Vec3A) -> Self {
        Self {
            min: self.min.min(p),
            max: self.max.max(p),
        }
    }

    /// The union of two boxes.
    #[inline]
    pub fn union(self, o: Aabb) -> Self {
        Self {
            min: self.min.min(o.min),
            max: self.max.max(o.max),
        }
    }

    /// The intersection of two boxes (possibly empty).
    #[inline]
    pub fn intersection(self, o: Aabb) -> Self {
        Self {
            min: self.min.max(o.min),
            max: self.max.min(o.max),
        }
    }

    /// True when `min <= max` on every axis (a point or flat box is not empty).
    #[inline]
    pub fn is_valid(&self) -> bool {
        self.min.cmple(self.max).all()
    }

    /// True when all six coordinates are finite.
    pub fn is_finite(&self) -> bool {
        self.min.is_finite() && self.max.is_finite()
    }

    /// `max - min`.
    #[inline]
    pub fn extent(&self) -> Vec3A {
        self.max - self.min
    }

    /// The centre.
    #[inline]
    pub fn center(&self) -> Vec3A {
        (self.min + self.max) * 0.5
    }

    /// Surface area (0 for an invalid box).
    #[inline]
    pub fn surface_area(&self) -> f32 {
        if !self.is_valid() {
            return 0.0;
        }
        let e = self.extent();
        2.0 * (e.x * e.y + e.y * e.z + e.z * e.x)
    }

    /// True when `p` lies in the closed box.
    #[inline]
    pub fn contains(&self, p: Vec3A) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max).all()
    }

    /// True when `o` lies inside this closed box.
    pub fn contains_box(&self, o: &Aabb) -> bool {
        o.min.cmpge(self.min).all() && o.max.cmple(self.max).all()
    }

    /// The axis of largest extent.
    pub fn largest_axis(&self) -> usize {
        let e = self.extent();
        if e.x >= e.y && e.x >= e.z {
            0
        } else if e.y >= e.z {
            1
        } else {
            2
        }
    }

    /// Robust scalar slab test (Tavian Barnes 2022, inclusive form; exit distances scaled by
    /// `SLAB_EXIT_SCALE`). Returns `(t_enter, t_exit)` clipped to
    /// `[t_min, t_max]` when the ray touches the closed box.
    ///
    /// Boundary policy: a ray that touches a face, edge or corner counts as a hit; a ray lying in
    /// a face plane (zero direction component, origin on the plane) hits iff it crosses the face.
    #[inline]
    /// Invalid rays ([`Ray::is_valid`](super::Ray::is_valid): NaN or infinite input, zero
    /// direction) never hit.
    pub fn intersect_ray(&self, ray: &super::Ray) -> Option<(f32, f32)> {
        if !ray.is_valid() {
            return None;
        }
        let mut t0 = ray.t_min;
        let mut t1 = ray.t_max;
        let inv = ray.inv_dir();
        for a in 0..3 {
            let ta = (self.min[a] - ray.origin[a]) * inv[a];
            let tb = (self.max[a] - ray.origin[a]) * inv[a];
            // Inclusive NaN-safe ordering: a NaN from 0*inf is swallowed by max/min against the
            // running interval, whichever argument order the hardware uses. Exit candidates are
            // scaled by 1 + 2γ(3) before they clip the interval.
            let g = super::SLAB_EXIT_SCALE;
            t0 = ta.max(t0).min(tb.max(t0));
            t1 = (ta * g).min(t1).max((tb * g).min(t1));
        }
        if t0 <= t1 {
            Some((t0, t1))
        } else {
            None
        }
    }
}
