//! Traces a frame's camera rays one by one through `Accel::intersect` (no tiles, no packets):
//! the smallest loop to count a structure's per-ray cost with `valgrind --tool=callgrind`
//! (`--toggle-collect` on its `intersect`, divided by the rays printed here).
//!
//! `cargo run --release --example single_rays -- [SCENE] [STRUCTURE] [SIZE]`, e.g.
//! `... -- ../shared/assets/khronos_Fox/Fox.glb bvh 128` (SCENE: a built-in scene name, 16K
//! triangles, or a scene file).

use dynray::procedural::Procedural;
use dynray::{Accel, AccelKind, AccelVisitor, Ray, Scene};

struct Run<'a> {
    scene: &'a Scene,
    size: u32,
}

impl AccelVisitor for Run<'_> {
    type Output = dynray::Result<()>;
    fn visit<A: Accel + 'static>(self, mut accel: A) -> Self::Output {
        let mut frame = self.scene.frame();
        let t = self.scene.frame_time(0);
        self.scene.evaluate(t, &mut frame);
        accel.update(&frame)?;
        let b = self.scene.camera().at(t).basis(self.size, self.size);
        let mut s = A::Scratch::default();
        let mut hits = 0usize;
        for i in 0..self.size * self.size {
            let ray = Ray::new(b.eye, b.dir(i % self.size, i / self.size));
            hits += accel.intersect(&frame, &ray, &mut s).is_some() as usize;
        }
        println!(
            "{}: {} rays, {hits} hits",
            accel.name(),
            self.size * self.size
        );
        Ok(())
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or_else(|| "twister".into());
    let kind = AccelKind::parse(&args.next().unwrap_or_else(|| "bvh".into()))?;
    let size: u32 = args.next().map_or(Ok(128), |s| s.parse())?;
    let scene = match Procedural::from_name(&name) {
        Some(p) => p.build(16_000, 1)?,
        None => dynray::io::load_scene(&name, &dynray::io::LoadOptions::default())?,
    };
    kind.visit(
        &scene,
        Run {
            scene: &scene,
            size,
        },
    )??;
    Ok(())
}
