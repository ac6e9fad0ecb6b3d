use crate::math::Ray;
use glam::Vec3A;

/// Four rays in structure-of-arrays layout: origins, directions, reciprocal directions
/// (`1/±0 = ±inf`), ranges and an active mask. Invalid rays (see [`Ray::is_valid`]) are inactive.
#[derive(Clone, Copy, Debug)]
pub struct Ray4 {
    pub o: [[f32; 4]; 3],
    pub d: [[f32; 4]; 3],
    pub inv_d: [[f32; 4]; 3],
    pub t_min: [f32; 4],
    pub t_max: [f32; 4],
    pub active: [bool; 4],
}

impl Ray4 {
    /// Packs four rays; invalid ones become inactive lanes.
    pub fn from_rays(rays: &[Ray; 4]) -> Self {
        let mut r = Self {
            o: [[0.0; 4]; 3],
            d: [[0.0; 4]; 3],
            inv_d: [[0.0; 4]; 3],
            t_min: [0.0; 4],
            t_max: [0.0; 4],
            active: [false; 4],
        };
        for (i, ray) in rays.iter().enumerate() {
            let inv = ray.inv_dir();
            for a in 0..3 {
                r.o[a][i] = ray.origin[a];
                r.d[a][i] = ray.dir[a];
                r.inv_d[a][i] = inv[a];
            }
            r.t_min[i] = ray.t_min;
            r.t_max[i] = ray.t_max;
            r.active[i] = ray.is_valid();
        }
        r
    }

    /// Lane `i` as a single ray.
    #[inline]
    pub fn lane(&self, i: usize) -> Ray {
        Ray {
            origin: Vec3A::new(self.o[0][i], self.o[1][i], self.o[2][i]),
            dir: Vec3A::new(self.d[0][i], self.d[1][i], self.d[2][i]),
            t_min: self.t_min[i],
            t_max: self.t_max[i],
        }
    }

    /// True when lane `i` is active.
    #[inline]
    pub fn is_active(&self, i: usize) -> bool {
        self.active[i]
    }
}
