//! Rendering: camera rays in `k·n` tiles handed out by rayon's work-stealing pool (dynamic load
//! balancing, Zachmann's notes §"Dynamic Load Balancing"), each tile traced through
//! [`Accel::trace_tile`], then shaded into a [`Film`] with only the channels asked for.

mod film;
mod light;
mod normals;
mod shaded;
mod tiles;

pub use film::{Aovs, Film};
pub use light::{Light, ShadeMode, Shading};
#[cfg(feature = "report")]
pub(crate) use shaded::lit_by;
pub use shaded::SHADOW_SLACK;
pub(crate) use tiles::TileLayout;
pub use tiles::DEFAULT_TILES_PER_THREAD;

use crate::accel::{Accel, Counters, Scratch, TileRays};
use crate::error::{Error, Result};
use crate::math::{Hit, Ray};
use crate::scene::{Camera, CameraBasis, Frame, Scene};
use crate::simd::Ray4;
use glam::Vec3A;
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::sync::Mutex;
use std::time::Instant;

/// What to render.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderSettings {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// `k` in `k·n` tiles (n = threads of the current rayon pool).
    pub tiles_per_thread: u32,
    /// The channels to fill.
    pub aovs: Aovs,
}

impl RenderSettings {
    /// Checks the image size (1..=16384 each way) and `k` (1..=1000).
    pub fn validate(&self) -> Result<()> {
        if !(1..=16384).contains(&self.width) || !(1..=16384).contains(&self.height) {
            return Err(Error::arg(
                "size",
                format!(
                    "{}x{} is outside 1x1..=16384x16384",
                    self.width, self.height
                ),
            ));
        }
        if !(1..=1000).contains(&self.tiles_per_thread) {
            return Err(Error::arg(
                "tiles-per-thread",
                format!("{} is outside 1..=1000", self.tiles_per_thread),
            ));
        }
        Ok(())
    }
}

/// One thread's state. Aligned to 128 bytes (two cache lines, the pair that x86 prefetches
/// together) so no two threads' slots share a line: the scratch's stamp and vector lengths are
/// written for every packet and pixel.
#[repr(align(128))]
struct Slot<S> {
    scratch: S,
    dirs: Vec<Vec3A>,
    /// The column parts of a perspective tile's directions ([`CameraBasis::column`]).
    cols: Vec<Vec3A>,
    /// Per-pixel ray origins of an orthographic camera's tile (empty: every ray starts at the
    /// eye).
    origins: Vec<Vec3A>,
    /// Shadow-ray directions (or points, for directional lights), their hits and the pixels
    /// that cast them (full shading mode).
    sdirs: Vec<Vec3A>,
    shits: Vec<Option<Hit>>,
    /// Whether the light reaches the point of each shadow ray.
    slit: Vec<bool>,
    active: Vec<u32>,
    /// The surface at each camera hit of the tile (full shading mode).
    surf: Vec<shaded::Surface>,
}

impl<S: Default> Slot<S> {
    fn new() -> Self {
        Self {
            scratch: S::default(),
            dirs: Vec::new(),
            cols: Vec::new(),
            origins: Vec::new(),
            sdirs: Vec::new(),
            shits: Vec::new(),
            slit: Vec::new(),
            active: Vec::new(),
            surf: Vec::new(),
        }
    }
}

/// Most lights the full mode shades with (one visibility bit each).
pub(crate) const MAX_LIGHTS: usize = 32;

/// Renders frames with one structure, keeping per-thread scratch state and the hit buffer
/// between frames (no per-frame allocation once sizes are stable).
pub struct Renderer<A: Accel> {
    slots: Vec<Mutex<Slot<A::Scratch>>>,
    hits: Vec<Option<Hit>>,
    layout: Option<TileLayout>,
    /// Full mode: vertex normals of the frame; the shaded colour, depth (when asked for), the
    /// other channels (when asked for) and the light bits of every pixel (tile-major).
    normals: normals::VertexNormals,
    color: Vec<[f32; 4]>,
    depth: Vec<f32>,
    extra: Vec<shaded::Extra>,
    vis: Vec<u32>,
    /// Shadow rays traced by the last full-mode frame, and the thread-seconds spent on them.
    shadow_rays: u64,
    shadow_secs: f64,
}

impl<A: Accel> Default for Renderer<A> {
    fn default() -> Self {
        Self {
            slots: Vec::new(),
            hits: Vec::new(),
            layout: None,
            normals: Default::default(),
            color: Vec::new(),
            depth: Vec::new(),
            extra: Vec::new(),
            vis: Vec::new(),
            shadow_rays: 0,
            shadow_secs: 0.0,
        }
    }
}

impl<A: Accel> Renderer<A> {
    /// A renderer with no state yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Traces the camera rays of `frame` through `accel` into the tile-major hit buffer (read it
    /// with [`Renderer::hit_at`] or [`Renderer::hits_row_major`]); returns the tile layout used.
    pub fn trace(
        &mut self,
        accel: &A,
        frame: &Frame,
        camera: &Camera,
        settings: &RenderSettings,
    ) -> Result<TileLayout> {
        settings.validate()?;
        let layout = self.layout_for(settings);
        let per = layout.tile_pixels();
        self.hits.resize(layout.tiles() * per, None);
        let basis = camera.basis(settings.width, settings.height);
        let slots = &self.slots;
        self.hits
            .par_chunks_mut(per)
            .with_max_len(1)
            .enumerate()
            .for_each(|(ti, out)| {
                let slot_i = rayon::current_thread_index().unwrap_or(0) % slots.len();
                // A poisoned slot only means another tile panicked; its scratch is still usable.
                let mut slot = slots[slot_i].lock().unwrap_or_else(|e| e.into_inner());
                Self::camera_tile(accel, frame, &basis, &layout, ti, &mut slot, out);
            });
        self.layout = Some(layout);
        Ok(layout)
    }

    /// The tile layout of `settings` on the current pool, with a slot per thread.
    fn layout_for(&mut self, settings: &RenderSettings) -> TileLayout {
        let threads = rayon::current_num_threads().max(1);
        while self.slots.len() < threads {
            self.slots.push(Mutex::new(Slot::new()));
        }
        TileLayout::new(
            settings.width,
            settings.height,
            threads as u32 * settings.tiles_per_thread,
        )
    }

    /// Traces the camera rays of tile `ti` into `out` (the slot's directions hold them after);
    /// returns the tile's width and ray count.
    fn camera_tile(
        accel: &A,
        frame: &Frame,
        basis: &CameraBasis,
        layout: &TileLayout,
        ti: usize,
        slot: &mut Slot<A::Scratch>,
        out: &mut [Option<Hit>],
    ) -> (u32, usize) {
        let (x0, y0, w, h) = layout.tile_rect(ti);
        slot.dirs.clear();
        slot.origins.clear();
        if basis.ortho {
            for y in y0..y0 + h {
                slot.dirs.extend((x0..x0 + w).map(|x| basis.dir(x, y)));
                slot.origins
                    .extend((x0..x0 + w).map(|x| basis.origin(x, y)));
            }
        } else {
            // `dir(x, y) = column(x) + row(y)` bit for bit: the columns once per tile, then one
            // addition per ray.
            slot.cols.clear();
            slot.cols.extend((x0..x0 + w).map(|x| basis.column(x)));
            for y in y0..y0 + h {
                let r = basis.row(y);
                slot.dirs.extend(slot.cols.iter().map(|&c| c + r));
            }
        }
        let n = (w * h) as usize;
        if basis.ortho {
            // Parallel rays from distinct origins: no common origin for the frustum paths, so
            // they go four at a time through the structure's exact 4-ray query (`Ray4` has an
            // origin per lane), the row's last packet padded with inactive lanes.
            for (k, o) in out[..n].chunks_mut(4).enumerate() {
                let four =
                    std::array::from_fn(|j| match (slot.origins.get(4 * k + j), j < o.len()) {
                        (Some(&origin), true) => Ray::new(origin, slot.dirs[4 * k + j]),
                        _ => Ray::new(Vec3A::ZERO, Vec3A::ZERO),
                    });
                let h = accel.intersect4(frame, &Ray4::from_rays(&four), &mut slot.scratch);
                let m = o.len();
                o.copy_from_slice(&h[..m]);
            }
        } else {
            let tile = TileRays {
                origin: basis.eye,
                dirs: &slot.dirs,
                width: w,
                t_max: f32::INFINITY,
            };
            accel.trace_tile(frame, &tile, &mut out[..n], &mut slot.scratch);
        }
        (w, n)
    }

    /// Bytes the renderer holds between frames (the hit buffer and the per-thread direction
    /// buffers, by capacity; the scratch states' own heap is not counted): constant once the
    /// image size and thread count are.
    pub fn memory_bytes(&self) -> usize {
        let dirs: usize = self
            .slots
            .iter()
            .map(|s| {
                let s = s.lock().unwrap_or_else(|e| e.into_inner());
                (s.dirs.capacity() + s.cols.capacity()) * std::mem::size_of::<Vec3A>()
            })
            .sum();
        self.hits.capacity() * std::mem::size_of::<Option<Hit>>()
            + self.slots.capacity() * std::mem::size_of::<Mutex<Slot<A::Scratch>>>()
            + self.normals.memory_bytes()
            + self.color.capacity() * 16
            + self.depth.capacity() * 4
            + self.extra.capacity() * std::mem::size_of::<shaded::Extra>()
            + self.vis.capacity() * 4
            + dirs
    }

    /// The hit of pixel `(x, y)` of the last [`Renderer::trace`].
    #[inline]
    pub fn hit_at(&self, x: u32, y: u32) -> Option<Hit> {
        let l = self.layout.as_ref()?;
        self.hits[l.index_of(x, y)]
    }

    /// Hits of the last trace, row-major.
    pub fn hits_row_major(&self) -> Vec<Option<Hit>> {
        let Some(l) = self.layout.as_ref() else {
            return Vec::new();
        };
        let mut v = Vec::with_capacity((l.width * l.height) as usize);
        for y in 0..l.height {
            for x in 0..l.width {
                v.push(self.hits[l.index_of(x, y)]);
            }
        }
        v
    }

    /// Sums the counters of all threads and resets them.
    pub fn take_counters(&mut self) -> Counters {
        let mut c = Counters::default();
        for s in &mut self.slots {
            let s = s.get_mut().unwrap_or_else(|e| e.into_inner());
            c.add(s.scratch.counters());
            *s.scratch.counters_mut() = Counters::default();
        }
        c
    }

    /// Traces and shades a frame into `film` (resized and reused).
    pub fn render(
        &mut self,
        accel: &A,
        scene: &Scene,
        frame: &Frame,
        settings: &RenderSettings,
        film: &mut Film,
    ) -> Result<()> {
        let camera = scene.camera().at(frame.time());
        let layout = self.trace(accel, frame, &camera, settings)?;
        film.reset(settings.width, settings.height, settings.aovs);
        let basis = camera.basis(settings.width, settings.height);
        film.shade(&layout, &self.hits, &basis, scene, frame, true);
        Ok(())
    }
}

impl<A: Accel> Renderer<A> {
    /// Traces and shades a frame in the full mode ([`ShadeMode::Full`]): camera rays, one shadow
    /// ray per hit and light (tiles from each point light), shading normals (the file's, else
    /// area-weighted) and the
    /// scene's albedo, into `film` (resized and reused). The `color` channel holds the shaded
    /// radiance; `albedo`, `shading_normal` and `visibility` are filled when asked for.
    pub fn render_full(
        &mut self,
        accel: &A,
        scene: &Scene,
        frame: &Frame,
        settings: &RenderSettings,
        shading: &Shading,
        film: &mut Film,
    ) -> Result<()> {
        settings.validate()?;
        if shading.lights.len() > MAX_LIGHTS {
            return Err(Error::arg(
                "lights",
                format!("{} lights, at most {MAX_LIGHTS}", shading.lights.len()),
            ));
        }
        let camera = scene.camera().at(frame.time());
        let layout = self.layout_for(settings);
        let per = layout.tile_pixels();
        let n = layout.tiles() * per;
        self.hits.resize(n, None);
        let a = settings.aovs;
        let extra = a.albedo || a.shading_normal || a.visibility || a.uv;
        self.color.resize(n, [0.0; 4]);
        self.depth.resize(if a.depth { n } else { 0 }, 0.0);
        self.extra
            .resize(if extra { n } else { 0 }, shaded::Extra::default());
        self.vis.resize(n, 0);
        self.normals.update(scene, frame);
        let basis = camera.basis(settings.width, settings.height);
        let fs = shaded::frame_shading(scene, frame, basis, shading, self.normals.get());
        let slots = &self.slots;
        let (shadow_rays, shadow_ns) = (AtomicU64::new(0), AtomicU64::new(0));
        // The optional channels' chunks, empty where the channel is not asked for.
        let (mut dc, mut ec) = (self.depth.chunks_mut(per), self.extra.chunks_mut(per));
        let optional: Vec<(&mut [f32], &mut [shaded::Extra])> = (0..layout.tiles())
            .map(|_| (dc.next().unwrap_or_default(), ec.next().unwrap_or_default()))
            .collect();
        self.hits
            .par_chunks_mut(per)
            .zip(self.color.par_chunks_mut(per))
            .zip(self.vis.par_chunks_mut(per))
            .zip(optional)
            .with_max_len(1)
            .enumerate()
            .for_each(|(ti, (((out, color), vis), (depth, extra)))| {
                let slot_i = rayon::current_thread_index().unwrap_or(0) % slots.len();
                let mut slot = slots[slot_i].lock().unwrap_or_else(|e| e.into_inner());
                let slot = &mut *slot;
                let (w, n) = Self::camera_tile(accel, frame, &basis, &layout, ti, slot, out);
                Self::surfaces(&fs, slot, &out[..n]);
                vis[..n].fill(0);
                let mut cast = 0;
                let t0 = Instant::now();
                for (l, light) in fs.lights.iter().enumerate() {
                    Self::shadow_tile(accel, &fs, slot, (l, light), &out[..n], w, &mut vis[..n]);
                    cast += slot.active.len() as u64;
                }
                let dt = t0.elapsed().as_nanos() as u64;
                shadow_rays.fetch_add(cast, Relaxed);
                shadow_ns.fetch_add(dt, Relaxed);
                let m = |len: usize| if len == 0 { 0 } else { n };
                let (dn, en) = (m(depth.len()), m(extra.len()));
                let tile_out = shaded::TileOut {
                    color: &mut color[..n],
                    depth: &mut depth[..dn],
                    extra: &mut extra[..en],
                };
                Self::shade_tile(
                    &fs,
                    (&slot.dirs, &slot.surf),
                    &out[..n],
                    &vis[..n],
                    tile_out,
                );
            });
        self.layout = Some(layout);
        self.shadow_rays = shadow_rays.into_inner();
        self.shadow_secs = shadow_ns.into_inner() as f64 * 1e-9;
        film.reset(settings.width, settings.height, settings.aovs);
        film.shade(&layout, &self.hits, &basis, scene, frame, false);
        film.shade_full(&layout, &self.hits, (&self.color, &self.depth, &self.extra));
        Ok(())
    }

    /// Shadow rays traced by the last [`Renderer::render_full`] (one per hit pixel and light
    /// on the lit side of its surface).
    pub fn shadow_rays(&self) -> u64 {
        self.shadow_rays
    }

    /// Seconds the threads spent gathering and tracing the shadow rays of the last
    /// [`Renderer::render_full`], summed over threads (divide by the thread count for the wall
    /// time they took).
    pub fn shadow_seconds(&self) -> f64 {
        self.shadow_secs
    }

    /// Shadow visibility bits of the last [`Renderer::render_full`] at pixel `(x, y)` (bit `l`
    /// set when light `l` reaches the point; 0 on misses).
    pub fn visibility_at(&self, x: u32, y: u32) -> u32 {
        self.layout
            .as_ref()
            .and_then(|l| self.vis.get(l.index_of(x, y)).copied())
            .unwrap_or(0)
    }
}

/// Renders one frame of `scene` at time `t` with `accel` (updating it first): the one-call path.
pub fn render_frame<A: Accel>(
    accel: &mut A,
    scene: &Scene,
    t: f32,
    settings: &RenderSettings,
) -> Result<Film> {
    let mut frame = scene.frame();
    scene.evaluate(t, &mut frame);
    accel.update(&frame)?;
    let mut film = Film::default();
    Renderer::new().render(accel, scene, &frame, settings, &mut film)?;
    Ok(film)
}
