//! Ties at shared vertices and edges: rays from the camera's eye aimed exactly at the posed
//! vertices of real animated meshes (each vertex shared by several triangles, so the closest
//! hits tie at equal `t` and the tie rule of `Hit::closer_than`, smallest `t` then smallest
//! triangle id, decides), and the camera's rays at odd image sizes (the centre row and column
//! run down the meshes' symmetry planes): every exact structure returns the flat f32 brute
//! force's hit bit for bit (the same kernel on the same vertices), through single rays, 4-ray
//! packets and tiles, at two times. A structure that prunes a box whose entry distance rounds
//! above the closest hit's `t` loses the tie to a larger triangle id.

mod common;
mod loaders_common;

use dynray::io::load_scene;
use dynray::{Accel, AccelKind, AccelVisitor, BruteF32, Hit, Ray, Scene};

/// The rays of one check: the eye, and directions at every vertex then the odd-size image's.
fn rays(scene: &Scene, t: f32) -> Vec<Ray> {
    let mut frame = scene.frame();
    scene.evaluate(t, &mut frame);
    let eye = scene.camera().at(t).basis(37, 29).eye;
    let mut rays: Vec<Ray> = frame
        .positions()
        .iter()
        .map(|&p| Ray::new(eye, p - eye))
        .filter(Ray::is_valid)
        .collect();
    rays.extend(common::scene_rays(scene, t, 37, 29));
    rays
}

/// One structure against the brute force on `rays` through every entry point; the first
/// difference, if any.
struct Check<'a> {
    scene: &'a Scene,
    time: f32,
    rays: &'a [Ray],
    want: &'a [Option<Hit>],
}

impl AccelVisitor for Check<'_> {
    type Output = Result<usize, String>;
    fn visit<A: Accel + 'static>(self, mut acc: A) -> Result<usize, String> {
        let mut frame = self.scene.frame();
        self.scene.evaluate(self.time, &mut frame);
        acc.update(&frame).map_err(|e| e.to_string())?;
        let name = acc.name();
        let paths = [
            ("single", common::trace_single(&acc, &frame, self.rays)),
            ("packet4", common::trace_packets4(&acc, &frame, self.rays)),
            ("tile", common::trace_tiles(&acc, &frame, self.rays)),
        ];
        for (path, got) in paths {
            let bad: Vec<usize> = (0..self.rays.len())
                .filter(|&i| got[i] != self.want[i])
                .collect();
            if let Some(&i) = bad.first() {
                return Err(format!(
                    "{name} {path}: {} of {} rays differ; ray {i} {:?}: {:?}, brute {:?}",
                    bad.len(),
                    self.rays.len(),
                    self.rays[i],
                    got[i],
                    self.want[i]
                ));
            }
        }
        Ok(self.want.iter().flatten().count())
    }
}

/// The exact structures that keep the tie rule: the bvh's every slab test prunes a box only
/// beyond the entry pad (`docs/bvh.md`), the grids walk every cell up to the hit's. The
/// kd-trees are not listed: they stop at the first cell whose exit is at or beyond the closest
/// hit (`h.t <= t1`) and skip a far cell when the hit is before its entry, with no pad for the
/// kernel's rounding of `t`, so on Fox and CesiumMan 2–7 % of these rays get a larger triangle
/// id at the same `t`, or a hit one ulp farther (README, "Exactness": a known problem).
const KINDS: [AccelKind; 6] = [
    AccelKind::Bvh,
    AccelKind::BvhRebuild,
    AccelKind::TwoLevel,
    AccelKind::Auto,
    AccelKind::Grid,
    AccelKind::GridCgt(16),
];

#[test]
fn ties_at_shared_vertices_equal_the_brute_force() {
    check_kinds(&KINDS);
}

fn check_kinds(kinds: &[AccelKind]) {
    let assets = loaders_common::assets();
    let mut failures = Vec::new();
    for file in ["khronos_Fox/Fox.glb", "khronos_CesiumMan/CesiumMan.glb"] {
        let scene = load_scene(assets.join(file), &Default::default())
            .unwrap_or_else(|e| panic!("{file}: {e}"));
        let (t0, t1) = scene.time_range();
        for t in [t0, t0 + (t1 - t0) * 0.37] {
            let rays = rays(&scene, t);
            let mut frame = scene.frame();
            scene.evaluate(t, &mut frame);
            let mut brute = BruteF32::default();
            brute.update(&frame).expect("brute");
            let want = common::trace_single(&brute, &frame, &rays);
            assert!(want.iter().flatten().count() > rays.len() / 4, "{file}");
            for &kind in kinds {
                let check = Check {
                    scene: &scene,
                    time: t,
                    rays: &rays,
                    want: &want,
                };
                match kind.visit(&scene, check) {
                    Ok(Ok(_)) => {}
                    Ok(Err(e)) => failures.push(format!("{file} t={t}: {e}")),
                    Err(e) => failures.push(format!("{file} {}: build: {e}", kind.name())),
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
