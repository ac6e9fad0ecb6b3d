//! Memory estimates before allocation (issue #16): the kd-tree, obvhs and the space-time
//! kd-tree check their estimated size against the budget (`dynray::budget`) before they build,
//! failing with [`Error::MemoryBudget`] (what, the estimate, the budget) when it does not fit;
//! with a normal budget they build, and the estimate bounds the measured `memory_bytes` from
//! above within a stated factor.
//!
//! The budget is process-wide, so every test here holds one lock while it changes it.

use dynray::budget::set_max_memory;
use dynray::procedural::Procedural;
use dynray::Error;
use dynray::Scene;
use dynray::{Accel, ObvhsBvh, ObvhsMode, SpaceTimeKd, SpaceTimeParams};
use dynray::{KdMode, KdTreeAccel};
use std::path::Path;
use std::sync::Mutex;

static BUDGET: Mutex<()> = Mutex::new(());

/// Scenes the estimates are checked on: procedural soups and real characters.
fn scenes() -> Vec<Scene> {
    let mut v = vec![
        Procedural::Twister.build(20_000, 1).unwrap(),
        Procedural::Marbles.build(20_000, 2).unwrap(),
    ];
    for f in [
        "../shared/assets/khronos_Fox/Fox.glb",
        "../shared/assets/khronos_CesiumMan/CesiumMan.glb",
    ] {
        let p = Path::new(f);
        if p.exists() {
            v.push(dynray::io::load(p, &Default::default()).unwrap().scene);
        }
    }
    v
}

/// The estimate in the budget error of `f` under a 1-byte budget, then `f`'s result under the
/// default budget.
fn estimate_then_build<T>(mut f: impl FnMut() -> dynray::Result<T>) -> (u64, String, T) {
    set_max_memory(1);
    let err = f().err().expect("a 1-byte budget must refuse the build");
    set_max_memory(0);
    let Error::MemoryBudget {
        what,
        bytes,
        budget,
    } = err
    else {
        panic!("expected a memory budget error, got {err}");
    };
    assert_eq!(budget, 1);
    (bytes, what, f().expect("the default budget builds"))
}

/// `measured ≤ estimate ≤ factor × measured`.
fn within(name: &str, estimate: u64, measured: u64, factor: u64) {
    eprintln!(
        "{name}: estimate {estimate} B, measured {measured} B, ratio {:.2}",
        estimate as f64 / measured as f64
    );
    assert!(measured > 0, "{name}");
    assert!(
        estimate >= measured,
        "{name}: estimate {estimate} < measured {measured}"
    );
    assert!(
        estimate <= factor * measured,
        "{name}: estimate {estimate} > {factor} × measured {measured}"
    );
}

#[test]
fn the_kd_tree_estimates_before_it_builds() {
    let _g = BUDGET.lock().unwrap_or_else(|e| e.into_inner());
    for scene in scenes() {
        let frame = scene.frame();
        let mut kd = KdTreeAccel::new(KdMode::Frustum);
        let (est, what, st) = estimate_then_build(|| kd.update(&frame));
        assert!(
            what.contains("kd-tree") && what.contains(&frame.len().to_string()),
            "{what}"
        );
        within(
            &format!("kdtree {}", scene.name()),
            est,
            st.memory_bytes as u64,
            8,
        );
    }
}

#[test]
fn obvhs_estimates_before_it_builds() {
    let _g = BUDGET.lock().unwrap_or_else(|e| e.into_inner());
    for scene in scenes() {
        let frame = scene.frame();
        for mode in [ObvhsMode::Rebuild, ObvhsMode::Refit, ObvhsMode::Cwbvh] {
            let mut b = ObvhsBvh::new(mode);
            let (est, what, st) = estimate_then_build(|| b.update(&frame));
            assert!(what.contains("obvhs"), "{what}");
            within(
                &format!("{mode:?} {}", scene.name()),
                est,
                st.memory_bytes as u64,
                8,
            );
        }
    }
}

#[test]
fn the_space_time_tree_estimates_before_it_samples_the_animation() {
    let _g = BUDGET.lock().unwrap_or_else(|e| e.into_inner());
    for scene in scenes() {
        let (est, what, st) =
            estimate_then_build(|| SpaceTimeKd::build(&scene, SpaceTimeParams::default()));
        assert!(what.contains("space-time kd-tree"), "{what}");
        // The sampled positions are transient (freed after the build): the rest of the
        // estimate is what the structure keeps.
        let samples = st.sampled_times().len() as u64 * scene.frame().positions().len() as u64 * 16;
        assert!(est > samples, "{what}");
        within(
            &format!("spacetime {}", scene.name()),
            est - samples,
            st.memory_bytes() as u64,
            8,
        );
    }
}
