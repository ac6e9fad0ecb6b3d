//! File lights (`KHR_lights_punctual`): read with their kind, colour and node, exposed, and
//! used instead of the key light: the bevy cube's three coloured spot lights colour the faces
//! they aim at.

mod common;

use dynray::io::LoadOptions;
use dynray::Aovs;
use dynray::PunctualKind;
use std::path::Path;

#[test]
fn spot_lights_of_the_file_light_the_scene() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/assets/bevy_animated_camera_and_light/animated_camera_and_light.glb");
    if !p.exists() {
        eprintln!("skipped: {} missing", p.display());
        return;
    }
    let l = dynray::io::load(&p, &LoadOptions::default()).unwrap();
    let scene = &l.scene;
    assert_eq!(scene.lights().len(), 3);
    let mut colours: Vec<[f32; 3]> = scene.lights().iter().map(|l| l.source.color).collect();
    colours.sort_by(|a, b| a.partial_cmp(b).unwrap());
    assert_eq!(colours, [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]);
    assert!(scene
        .lights()
        .iter()
        .all(|l| matches!(l.source.kind, PunctualKind::Spot { .. })));
    let aovs = Aovs {
        visibility: true,
        ..Aovs::default()
    };
    let film = common::render_full_reference(scene, 48, aovs);
    let c = film.color.as_ref().unwrap();
    for k in 0..3 {
        let dominant = c
            .iter()
            .filter(|p| (0..3).all(|j| j == k || p[k] > 4.0 * p[j] + 0.05))
            .count();
        assert!(
            dominant > 10,
            "channel {k}: {dominant} pixels lit by its spot"
        );
    }
    let vis = film.visibility.as_ref().unwrap();
    assert!(vis.iter().any(|&v| v >= 1.0));
}
