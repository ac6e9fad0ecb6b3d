//! Surface appearance: materials, textures and per-vertex attributes (texture coordinates,
//! vertex colours), as the glTF 2.0 specification defines them (§3.9 materials, §3.8
//! textures and samplers) and the full shading mode reads them at a hit.
//!
//! **Base colour** at a hit with barycentrics `(1−u−v, u, v)` on vertices `0, 1, 2`:
//! `ρ = baseColorFactor · COLOR_0(b) · texture(uv(b))`, where attributes are interpolated
//! linearly, `uv(b) = (1−u−v)·uv₀ + u·uv₁ + v·uv₂`, and the texture is sampled with the
//! sampler's wrap mode per axis and bilinear (or nearest) filtering of the linear-light texels.
//! Texels are stored as 8-bit sRGB and turned into linear light by the sRGB transfer function
//! (IEC 61966-2-1) before filtering, as §3.9.2 requires for base colour textures.

use std::sync::OnceLock;

/// How a texture coordinate outside `[0, 1]` is mapped (glTF sampler `wrapS`/`wrapT`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[non_exhaustive]
pub enum Wrap {
    /// `REPEAT` (10497): the fractional part.
    #[default]
    Repeat,
    /// `CLAMP_TO_EDGE` (33071).
    Clamp,
    /// `MIRRORED_REPEAT` (33648).
    Mirror,
}

/// Texture filtering (glTF sampler `magFilter`; minification uses the same filter, no mipmaps).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[non_exhaustive]
pub enum Filter {
    /// `NEAREST` (9728).
    Nearest,
    /// `LINEAR` (9729), the default.
    #[default]
    Bilinear,
}

/// A decoded image: `width × height` RGBA texels, 8-bit sRGB (alpha linear), row 0 at the top
/// (texture coordinate `v = 0`).
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Texels per row.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// `width · height` RGBA texels, row-major.
    pub texels: Vec<[u8; 4]>,
}

/// A texture: an image with a sampler.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Texture {
    /// Index into [`Appearance::images`]; `None` when the file's image could not be used (see
    /// the loader's warnings): the texture then samples as white.
    pub image: Option<u32>,
    /// Wrap mode along `u`.
    pub wrap_s: Wrap,
    /// Wrap mode along `v`.
    pub wrap_t: Wrap,
    /// Filter.
    pub filter: Filter,
}

/// How a material's alpha is used (glTF `alphaMode`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[non_exhaustive]
pub enum AlphaMode {
    /// `OPAQUE`: alpha ignored.
    #[default]
    Opaque,
    /// `MASK`: a point whose alpha is below the cutoff is not part of the surface.
    Mask(f32),
    /// `BLEND`: rendered as opaque (blending is not modelled; `dynray info` lists it).
    Blend,
}

/// A material (the parts the full mode models).
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    /// Name from the file (may be empty).
    pub name: String,
    /// Linear RGBA factor.
    pub base_color: [f32; 4],
    /// Base colour texture and the texture coordinate set it reads.
    pub base_texture: Option<TextureRef>,
    /// Linear emitted radiance (emissive factor times `KHR_materials_emissive_strength`).
    pub emissive: [f32; 3],
    /// False: only the side the triangle's winding faces (counter-clockwise) is the surface.
    pub double_sided: bool,
    /// Alpha mode.
    pub alpha: AlphaMode,
}

impl Default for Material {
    fn default() -> Self {
        Self {
            name: String::new(),
            base_color: [1.0; 4],
            base_texture: None,
            emissive: [0.0; 3],
            double_sided: true,
            alpha: AlphaMode::Opaque,
        }
    }
}

/// A material's use of a texture.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TextureRef {
    /// Index into [`Appearance::textures`].
    pub texture: u32,
    /// The `TEXCOORD_n` set (the loader stores that set in [`Appearance::uv`]).
    pub tex_coord: u32,
}

/// The appearance of a whole scene: materials, textures and per-vertex attributes. Empty for
/// scenes without materials, which then shade with each mesh's colour.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Appearance {
    /// Every material.
    pub materials: Vec<Material>,
    /// Every texture.
    pub textures: Vec<Texture>,
    /// Every decoded image (each decoded once per scene).
    pub images: Vec<Image>,
    /// The material of every mesh (`None`: the mesh's colour).
    pub mesh_material: Vec<Option<u32>>,
    /// Texture coordinates of every vertex (the set its material's base colour texture reads;
    /// zeros where a mesh has none); empty when no mesh has any.
    pub uv: Vec<[f32; 2]>,
    /// `COLOR_0` (linear RGBA) of every vertex (white where a mesh has none); empty when no
    /// mesh has any.
    pub color: Vec<[f32; 4]>,
    /// What the file's materials use that is not modelled (for `dynray info`).
    pub unmodelled: Vec<String>,
}

/// The linear-light value of every 8-bit sRGB code.
fn srgb_lut() -> &'static [f32; 256] {
    static LUT: OnceLock<[f32; 256]> = OnceLock::new();
    LUT.get_or_init(|| std::array::from_fn(|i| srgb_to_linear(i as f32 / 255.0)))
}

/// The sRGB transfer function's inverse (IEC 61966-2-1).
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// The sRGB transfer function (linear light to the encoded value, both in `[0, 1]`).
pub fn linear_to_srgb(c: f32) -> f32 {
    let c = c.clamp(0.0, 1.0);
    if c <= 0.003_130_8 {
        c * 12.92
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

/// Texel index along an axis of `n` texels for integer coordinate `i` under `wrap`.
#[inline]
fn wrap_index(i: i64, n: u32, wrap: Wrap) -> u32 {
    let n = i64::from(n.max(1));
    match wrap {
        Wrap::Repeat => i.rem_euclid(n) as u32,
        Wrap::Clamp => i.clamp(0, n - 1) as u32,
        Wrap::Mirror => {
            let m = i.rem_euclid(2 * n);
            (if m < n { m } else { 2 * n - 1 - m }) as u32
        }
    }
}

/// The two texels a bilinear lookup blends along an axis of `n` texels at coordinate `c`
/// (texel units after scaling, before the half-texel shift), wrapped by `wrap`, and the weight
/// of the second. One wrap per axis and texel: inside the image (the common case) no division.
#[inline]
fn bilinear_axis(c: f64, n: u32, wrap: Wrap) -> (usize, usize, f32) {
    let x = c * f64::from(n) - 0.5;
    // `floor` without the libm call (no SSE4.1 rounding in the x86_64 baseline): `|x|` is below
    // 2⁵³ (coordinates are clamped to ±10⁶, sides to 16384), so the truncation is exact.
    let t = x as i64;
    let i = t - i64::from((t as f64) > x);
    let f = (x - i as f64) as f32;
    if i >= 0 && i + 1 < i64::from(n) {
        (i as usize, i as usize + 1, f)
    } else {
        (
            wrap_index(i, n, wrap) as usize,
            wrap_index(i + 1, n, wrap) as usize,
            f,
        )
    }
}

impl Image {
    /// The linear-light RGBA texel at index `i` through the sRGB table `lut` (white past the
    /// end of an image whose texels are fewer than its size says).
    #[inline]
    fn texel(&self, lut: &[f32; 256], i: usize) -> [f32; 4] {
        let t = self.texels.get(i).copied().unwrap_or([255; 4]);
        [
            lut[t[0] as usize],
            lut[t[1] as usize],
            lut[t[2] as usize],
            f32::from(t[3]) / 255.0,
        ]
    }
}

impl Image {
    /// The mean linear-light RGB of the image (white when empty), a flat colour for the
    /// eye-light mode.
    pub fn mean_linear(&self) -> [f32; 3] {
        if self.texels.is_empty() {
            return [1.0; 3];
        }
        let lut = srgb_lut();
        let mut s = [0.0f64; 3];
        for t in &self.texels {
            for k in 0..3 {
                s[k] += f64::from(lut[t[k] as usize]);
            }
        }
        s.map(|v| (v / self.texels.len() as f64) as f32)
    }
}

impl Texture {
    /// The linear RGBA value at texture coordinate `uv` (white without an image; a non-finite
    /// coordinate reads texel `(0, 0)`).
    pub fn sample(&self, images: &[Image], uv: [f32; 2]) -> [f32; 4] {
        let Some(img) = self.image.and_then(|i| images.get(i as usize)) else {
            return [1.0; 4];
        };
        if img.texels.is_empty() {
            return [1.0; 4];
        }
        let fin = |c: f32| {
            if c.is_finite() {
                c.clamp(-1e6, 1e6)
            } else {
                0.0
            }
        };
        let (u, v) = (fin(uv[0]) as f64, fin(uv[1]) as f64);
        let lut = srgb_lut();
        let w = img.width as usize;
        match self.filter {
            Filter::Nearest => {
                let at = |c: f64, n: u32, wrap| {
                    wrap_index((c * f64::from(n) - 0.5).round() as i64, n, wrap) as usize
                };
                let (x, y) = (
                    at(u, img.width, self.wrap_s),
                    at(v, img.height, self.wrap_t),
                );
                img.texel(lut, y * w + x)
            }
            Filter::Bilinear => {
                let (x0, x1, fx) = bilinear_axis(u, img.width, self.wrap_s);
                let (y0, y1, fy) = bilinear_axis(v, img.height, self.wrap_t);
                let (r0, r1) = (y0 * w, y1 * w);
                let (a, b) = (img.texel(lut, r0 + x0), img.texel(lut, r0 + x1));
                let (c, d) = (img.texel(lut, r1 + x0), img.texel(lut, r1 + x1));
                std::array::from_fn(|k| {
                    let top = a[k] + (b[k] - a[k]) * fx;
                    let bot = c[k] + (d[k] - c[k]) * fx;
                    top + (bot - top) * fy
                })
            }
        }
    }
}

impl Appearance {
    /// The material of mesh `m`, if it has one.
    pub fn material_of(&self, m: u32) -> Option<&Material> {
        let i = (*self.mesh_material.get(m as usize)?)?;
        self.materials.get(i as usize)
    }

    /// The interpolated texture coordinate at barycentrics `(u, v)` of triangle `t` (zeros
    /// without coordinates).
    pub fn uv_at(&self, t: [u32; 3], u: f32, v: f32) -> [f32; 2] {
        let get = |i: u32| self.uv.get(i as usize).copied().unwrap_or([0.0; 2]);
        let (a, b, c) = (get(t[0]), get(t[1]), get(t[2]));
        let w = 1.0 - u - v;
        [
            a[0] * w + b[0] * u + c[0] * v,
            a[1] * w + b[1] * u + c[1] * v,
        ]
    }

    /// The interpolated `COLOR_0` at barycentrics `(u, v)` of triangle `t` (white without).
    pub fn color_at(&self, t: [u32; 3], u: f32, v: f32) -> [f32; 4] {
        if self.color.is_empty() {
            return [1.0; 4];
        }
        let get = |i: u32| self.color.get(i as usize).copied().unwrap_or([1.0; 4]);
        let (a, b, c) = (get(t[0]), get(t[1]), get(t[2]));
        let w = 1.0 - u - v;
        std::array::from_fn(|k| a[k] * w + b[k] * u + c[k] * v)
    }

    /// The base colour (linear RGBA) of mesh `mesh` at barycentrics `(u, v)` of triangle `t`;
    /// `None` when the mesh has no material.
    pub fn base_color(&self, mesh: u32, t: [u32; 3], u: f32, v: f32) -> Option<[f32; 4]> {
        let m = self.material_of(mesh)?;
        let tex = m
            .base_texture
            .and_then(|r| self.textures.get(r.texture as usize));
        Some(self.base_color_with(m, tex, t, u, v, self.uv_at(t, u, v)))
    }

    /// [`Appearance::base_color`] with the material `m`, its texture `tex` and the texture
    /// coordinate `uv` at the hit already looked up (the shading pass reads them once).
    #[inline]
    pub(crate) fn base_color_with(
        &self,
        m: &Material,
        tex: Option<&Texture>,
        t: [u32; 3],
        u: f32,
        v: f32,
        uv: [f32; 2],
    ) -> [f32; 4] {
        let vc = self.color_at(t, u, v);
        let tex = tex.map_or([1.0; 4], |tx| tx.sample(&self.images, uv));
        std::array::from_fn(|k| m.base_color[k] * vc[k] * tex[k])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn img() -> Vec<Image> {
        // 2×2: red, green / blue, white (sRGB 255 = linear 1).
        vec![Image {
            width: 2,
            height: 2,
            texels: vec![
                [255, 0, 0, 255],
                [0, 255, 0, 255],
                [0, 0, 255, 255],
                [255, 255, 255, 255],
            ],
        }]
    }

    /// Texel centres read their texel; row 0 is `v = 0`; wrap modes fold coordinates as the
    /// glTF sampler modes say; bilinear halfway between two texels is their mean.
    #[test]
    fn sampling_wraps_and_filters() {
        let ims = img();
        let t = Texture {
            image: Some(0),
            ..Texture::default()
        };
        assert_eq!(t.sample(&ims, [0.25, 0.25]), [1.0, 0.0, 0.0, 1.0]);
        assert_eq!(t.sample(&ims, [0.75, 0.25]), [0.0, 1.0, 0.0, 1.0]);
        assert_eq!(t.sample(&ims, [0.25, 0.75]), [0.0, 0.0, 1.0, 1.0]);
        assert_eq!(t.sample(&ims, [1.25, 0.25]), [1.0, 0.0, 0.0, 1.0]); // repeat
        let half = t.sample(&ims, [0.5, 0.25]);
        assert!((half[0] - 0.5).abs() < 1e-6 && (half[1] - 0.5).abs() < 1e-6);
        let c = Texture {
            wrap_s: Wrap::Clamp,
            filter: Filter::Nearest,
            ..t
        };
        assert_eq!(c.sample(&ims, [7.0, 0.25]), [0.0, 1.0, 0.0, 1.0]);
        let m = Texture {
            wrap_s: Wrap::Mirror,
            filter: Filter::Nearest,
            ..t
        };
        // u = 1.25 mirrors to 0.75.
        assert_eq!(m.sample(&ims, [1.25, 0.25]), [0.0, 1.0, 0.0, 1.0]);
        assert_eq!(wrap_index(-1, 4, Wrap::Mirror), 0);
        assert_eq!(wrap_index(4, 4, Wrap::Mirror), 3);
        assert_eq!(wrap_index(-1, 4, Wrap::Repeat), 3);
        // No image, or non-finite coordinates: no panic.
        assert_eq!(Texture::default().sample(&ims, [0.3, 0.3]), [1.0; 4]);
        let _ = t.sample(&ims, [f32::NAN, f32::INFINITY]);
        assert!((srgb_to_linear(linear_to_srgb(0.2)) - 0.2).abs() < 1e-5);
    }

    /// The lookup with every texel wrapped on its own (8 wraps per bilinear sample), as the
    /// glTF sampler defines it: the twin the one-wrap-per-axis lookup must equal bit for bit.
    fn sample_per_texel(t: &Texture, img: &Image, uv: [f32; 2]) -> [f32; 4] {
        let x = uv[0].clamp(-1e6, 1e6) as f64 * f64::from(img.width) - 0.5;
        let y = uv[1].clamp(-1e6, 1e6) as f64 * f64::from(img.height) - 0.5;
        let lut = srgb_lut();
        let at = |i: i64, j: i64| {
            let (x, y) = (
                wrap_index(i, img.width, t.wrap_s),
                wrap_index(j, img.height, t.wrap_t),
            );
            img.texel(lut, y as usize * img.width as usize + x as usize)
        };
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = ((x - x0) as f32, (y - y0) as f32);
        let (i, j) = (x0 as i64, y0 as i64);
        let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i, j + 1), at(i + 1, j + 1));
        std::array::from_fn(|k| {
            let top = a[k] + (b[k] - a[k]) * fx;
            let bot = c[k] + (d[k] - c[k]) * fx;
            top + (bot - top) * fy
        })
    }

    /// Bilinear lookups equal the per-texel twin bit for bit, for every wrap mode on both axes,
    /// inside and outside `[0, 1]`, on odd and one-texel-wide images.
    #[test]
    fn one_wrap_per_axis_equals_per_texel_wraps() {
        let modes = [Wrap::Repeat, Wrap::Clamp, Wrap::Mirror];
        for (w, h) in [(5u32, 3u32), (1, 4), (2, 2)] {
            let img = Image {
                width: w,
                height: h,
                texels: (0..w * h)
                    .map(|i| [(i * 37) as u8, (i * 91 + 5) as u8, (i * 13) as u8, 200])
                    .collect(),
            };
            let images = [img.clone()];
            let mut seed = 0x2545_f491_u32;
            for &wrap_s in &modes {
                for &wrap_t in &modes {
                    let t = Texture {
                        image: Some(0),
                        wrap_s,
                        wrap_t,
                        filter: Filter::Bilinear,
                    };
                    for _ in 0..500 {
                        seed ^= seed << 13;
                        seed ^= seed >> 17;
                        seed ^= seed << 5;
                        let u = (seed % 4000) as f32 / 1000.0 - 2.0;
                        let v = (seed / 4000 % 4000) as f32 / 1000.0 - 2.0;
                        let (got, want) = (
                            t.sample(&images, [u, v]),
                            sample_per_texel(&t, &img, [u, v]),
                        );
                        assert_eq!(
                            got.map(f32::to_bits),
                            want.map(f32::to_bits),
                            "{w}x{h} {wrap_s:?}/{wrap_t:?} at ({u}, {v})"
                        );
                    }
                }
            }
        }
    }
}
