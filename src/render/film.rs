use super::TileLayout;
use crate::geom::geometric_normal;
use crate::math::Hit;
use crate::scene::CameraBasis;
use crate::scene::{Frame, Scene};
use rayon::prelude::*;

/// Which channels (arbitrary output variables) a film holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Aovs {
    /// `R,G,B,A`: eye-light shading (`colour · (0.2 + 0.8·|n·d̂|)`), alpha 1 on hits.
    pub color: bool,
    /// `Z`: distance along the ray (`t·|d|`), `+inf` on misses.
    pub depth: bool,
    /// `N.X,N.Y,N.Z`: unit geometric normal `(v1−v0)×(v2−v0)`, zero on misses.
    pub normal: bool,
    /// `tri_id`: triangle index, `u32::MAX` on misses.
    pub tri_id: bool,
    /// `mesh_id`: mesh index, `u32::MAX` on misses.
    pub mesh_id: bool,
    /// `albedo.R,G,B`: the surface's base colour (full shading mode), zero on misses.
    pub albedo: bool,
    /// `Ns.X,Ns.Y,Ns.Z`: unit interpolated shading normal (full mode), zero on misses.
    pub shading_normal: bool,
    /// `visibility`: number of lights that reach the point (full mode), zero on misses.
    pub visibility: bool,
    /// `uv.U,uv.V`: interpolated texture coordinates (full mode), zero on misses and on meshes
    /// without coordinates.
    pub uv: bool,
}

impl Default for Aovs {
    fn default() -> Self {
        Self {
            color: true,
            depth: true,
            normal: false,
            tri_id: false,
            mesh_id: false,
            albedo: false,
            shading_normal: false,
            visibility: false,
            uv: false,
        }
    }
}

impl Aovs {
    /// Every channel.
    pub const ALL: Aovs = Aovs {
        color: true,
        depth: true,
        normal: true,
        tri_id: true,
        mesh_id: true,
        albedo: true,
        shading_normal: true,
        visibility: true,
        uv: true,
    };
    /// Parses a comma-separated list of `color,z,normal,tri,mesh` (or `all`).
    pub fn parse(s: &str) -> Result<Aovs, String> {
        let none = Aovs {
            color: false,
            depth: false,
            normal: false,
            tri_id: false,
            mesh_id: false,
            albedo: false,
            shading_normal: false,
            visibility: false,
            uv: false,
        };
        let mut a = none;
        for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            match part {
                "all" => a = Aovs::ALL,
                "color" | "rgba" | "rgb" => a.color = true,
                "z" | "depth" => a.depth = true,
                "normal" | "n" => a.normal = true,
                "tri" | "tri_id" => a.tri_id = true,
                "mesh" | "mesh_id" => a.mesh_id = true,
                "albedo" => a.albedo = true,
                "shading_normal" | "ns" => a.shading_normal = true,
                "visibility" | "vis" => a.visibility = true,
                "uv" => a.uv = true,
                other => {
                    return Err(format!(
                        "unknown channel `{other}` (expected color, z, normal, tri, mesh, \
                         albedo, shading_normal, visibility, uv or all)"
                    ))
                }
            }
        }
        if a == none {
            return Err("no channel selected".into());
        }
        Ok(a)
    }
}

/// Rendered channels of one frame, row-major. Only the channels asked for are allocated.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Film {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Linear RGBA, row-major (when asked for).
    pub color: Option<Vec<[f32; 4]>>,
    /// Hit distance, `inf` for a miss (when asked for).
    pub depth: Option<Vec<f32>>,
    /// Geometric normal of the hit triangle (when asked for).
    pub normal: Option<Vec<[f32; 3]>>,
    /// Triangle index, `u32::MAX` for a miss (when asked for).
    pub tri_id: Option<Vec<u32>>,
    /// Mesh index, `u32::MAX` for a miss (when asked for).
    pub mesh_id: Option<Vec<u32>>,
    /// Base colour (full mode).
    pub albedo: Option<Vec<[f32; 3]>>,
    /// Shading normal (full mode).
    pub shading_normal: Option<Vec<[f32; 3]>>,
    /// Lights reaching the point (full mode).
    pub visibility: Option<Vec<f32>>,
    /// Texture coordinates (full mode).
    pub uv: Option<Vec<[f32; 2]>>,
}

fn keep<T: Clone>(slot: &mut Option<Vec<T>>, on: bool, n: usize, fill: T) {
    if on {
        let v = slot.get_or_insert_with(Vec::new);
        v.clear();
        v.resize(n, fill);
    } else {
        *slot = None;
    }
}

/// Sets the pixels of the row-major channel `v` (`layout.width` per row), in parallel over rows,
/// to `f(x, y, i)` (`i`: the pixel's index in the tile-major buffers), keeping those where it
/// gives `None`. Rows are walked by the tile spans of [`TileLayout::row_spans`].
fn fill_rows<T: Send>(
    v: &mut [T],
    layout: &TileLayout,
    f: impl Fn(u32, u32, usize) -> Option<T> + Sync,
) {
    let w = layout.width as usize;
    v.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        let y = y as u32;
        for (x0, start, len) in layout.row_spans(y) {
            for (k, o) in row[x0..x0 + len].iter_mut().enumerate() {
                if let Some(val) = f((x0 + k) as u32, y, start + k) {
                    *o = val;
                }
            }
        }
    });
}

/// Copies the tile-major `src` into the row-major channel `v` (`layout.width` per row), in
/// parallel over rows, one slice copy per tile span of a row.
fn copy_rows<T: Copy + Send + Sync>(v: &mut [T], layout: &TileLayout, src: &[T]) {
    let w = layout.width as usize;
    v.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x0, start, len) in layout.row_spans(y as u32) {
            row[x0..x0 + len].copy_from_slice(&src[start..start + len]);
        }
    });
}

/// The colour of pixels that hit nothing.
pub(super) const BACKGROUND: [f32; 4] = [0.05, 0.05, 0.08, 0.0];

impl Film {
    /// Bytes of one film of `width × height` with the channels of `aovs`.
    pub fn estimate_bytes(width: u32, height: u32, aovs: &Aovs) -> u64 {
        let per_pixel = 16 * aovs.color as u64
            + 4 * aovs.depth as u64
            + 12 * aovs.normal as u64
            + 4 * aovs.tri_id as u64
            + 4 * aovs.mesh_id as u64
            + 12 * aovs.albedo as u64
            + 12 * aovs.shading_normal as u64
            + 4 * aovs.visibility as u64
            + 8 * aovs.uv as u64;
        width as u64 * height as u64 * per_pixel
    }

    /// Resizes to `width × height` with the channels of `aovs`, reusing buffers.
    pub fn reset(&mut self, width: u32, height: u32, aovs: Aovs) {
        let n = (width * height) as usize;
        self.width = width;
        self.height = height;
        keep(&mut self.color, aovs.color, n, BACKGROUND);
        keep(&mut self.depth, aovs.depth, n, f32::INFINITY);
        keep(&mut self.normal, aovs.normal, n, [0.0; 3]);
        keep(&mut self.tri_id, aovs.tri_id, n, u32::MAX);
        keep(&mut self.mesh_id, aovs.mesh_id, n, u32::MAX);
        keep(&mut self.albedo, aovs.albedo, n, [0.0; 3]);
        keep(&mut self.shading_normal, aovs.shading_normal, n, [0.0; 3]);
        keep(&mut self.visibility, aovs.visibility, n, 0.0);
        keep(&mut self.uv, aovs.uv, n, [0.0; 2]);
    }

    /// Copies the full mode's tile-major channels into the film's rows: colour (the background
    /// on misses), depth when `depth` is not empty, and albedo, shading normal, visibility and
    /// uv from `extra` when it is not empty (misses keep their zeros).
    pub(crate) fn shade_full(
        &mut self,
        layout: &TileLayout,
        hits: &[Option<Hit>],
        (color, depth, extra): (&[[f32; 4]], &[f32], &[super::shaded::Extra]),
    ) {
        if let Some(v) = self.color.as_mut() {
            copy_rows(v, layout, color);
        }
        if let (Some(v), false) = (self.depth.as_mut(), depth.is_empty()) {
            copy_rows(v, layout, depth);
        }
        if extra.is_empty() {
            return;
        }
        let at = |i: usize| hits[i].map(|_| &extra[i]);
        if let Some(v) = self.albedo.as_mut() {
            fill_rows(v, layout, |_, _, i| at(i).map(|s| s.albedo));
        }
        if let Some(v) = self.shading_normal.as_mut() {
            fill_rows(v, layout, |_, _, i| at(i).map(|s| s.normal));
        }
        if let Some(v) = self.visibility.as_mut() {
            fill_rows(v, layout, |_, _, i| at(i).map(|s| s.visible));
        }
        if let Some(v) = self.uv.as_mut() {
            fill_rows(v, layout, |_, _, i| at(i).map(|s| s.uv));
        }
    }

    /// Fills the channels from tile-major hits (parallel over rows); the colour and depth
    /// channels only when `eye` (the full mode writes its own).
    pub(crate) fn shade(
        &mut self,
        layout: &TileLayout,
        hits: &[Option<Hit>],
        basis: &CameraBasis,
        scene: &Scene,
        frame: &Frame,
        eye: bool,
    ) {
        if let (Some(c), true) = (self.color.as_mut(), eye) {
            fill_rows(c, layout, |x, y, i| {
                let h = hits[i]?;
                let [a, b, cc] = frame.tri(h.tri);
                let n = geometric_normal(a, b, cc);
                let d = basis.dir(x, y).normalize_or_zero();
                let k = 0.2 + 0.8 * n.dot(d).abs();
                let base = scene
                    .meshes()
                    .get(h.mesh as usize)
                    .map_or([0.8; 3], |m| m.color);
                Some([base[0] * k, base[1] * k, base[2] * k, 1.0])
            });
        }
        if let (Some(z), true) = (self.depth.as_mut(), eye) {
            fill_rows(z, layout, |x, y, i| {
                hits[i].map(|h| h.t * basis.dir(x, y).length())
            });
        }
        if let Some(nn) = self.normal.as_mut() {
            fill_rows(nn, layout, |_, _, i| {
                let h = hits[i]?;
                let [a, b, c] = frame.tri(h.tri);
                Some(geometric_normal(a, b, c).to_array())
            });
        }
        if let Some(ids) = self.tri_id.as_mut() {
            fill_rows(ids, layout, |_, _, i| hits[i].map(|h| h.tri));
        }
        if let Some(ids) = self.mesh_id.as_mut() {
            fill_rows(ids, layout, |_, _, i| hits[i].map(|h| h.mesh));
        }
    }

    /// The colour channel as 8-bit sRGB RGBA (the sRGB transfer function of IEC 61966-2-1 on
    /// the linear radiance, clamped to `[0, 1]`; alpha linear), for PNG previews.
    pub fn color_rgba8(&self) -> Option<Vec<u8>> {
        let c = self.color.as_ref()?;
        let enc = |v: f32| (crate::scene::linear_to_srgb(v) * 255.0 + 0.5) as u8;
        Some(
            c.iter()
                .flat_map(|p| {
                    [
                        enc(p[0]),
                        enc(p[1]),
                        enc(p[2]),
                        (p[3].clamp(0.0, 1.0) * 255.0) as u8,
                    ]
                })
                .collect(),
        )
    }
}
