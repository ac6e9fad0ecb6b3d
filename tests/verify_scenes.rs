//! Whole-frame verification of the small real scenes: every ray of every frame through the f64
//! reference and through every exact structure (`AccelKind::is_exact`), as `dynray verify` does;
//! 0 disagreements allowed.

use dynray::report::{is_brute_force, BenchConfig, Report};
use dynray::AccelKind;
use std::path::Path;

#[test]
fn small_real_scenes_agree_on_every_ray_of_every_frame() {
    let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/assets");
    let kinds: Vec<AccelKind> = AccelKind::ALL
        .iter()
        .copied()
        .filter(|k| k.is_exact() && !is_brute_force(*k))
        .collect();
    let mut checked = 0;
    for f in [
        "khronos_AnimatedTriangle/AnimatedTriangle.gltf",
        "khronos_SimpleSkin/SimpleSkin.gltf",
        "khronos_AnimatedMorphCube/AnimatedMorphCube.glb",
        "khronos_BoxAnimated/BoxAnimated.glb",
        "threejs_SimpleSkinning/SimpleSkinning.gltf",
    ] {
        let path = assets.join(f);
        if !path.exists() {
            eprintln!("skipped: {} not present", path.display());
            continue;
        }
        let scene = dynray::io::load(&path, &Default::default())
            .expect("load")
            .scene;
        let mut config = BenchConfig::new(f);
        config.width = 40;
        config.height = 40;
        config.frames = (0..scene.frame_count().max(1)).collect();
        config.check_rays = usize::MAX;
        let report = Report::run(&scene, &kinds, &config).expect("run");
        let rays = config.frames.len() as u64 * 1600;
        for row in &report.rows {
            assert_eq!(row.tally.rays, rays, "{f} {}", row.structure);
            assert_eq!(
                row.tally.disagreements(),
                0,
                "{f} {}: {}",
                row.structure,
                row.tally
            );
        }
        checked += 1;
    }
    assert!(checked > 0 || !assets.exists());
}
