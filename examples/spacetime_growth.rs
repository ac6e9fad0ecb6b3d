//! Prints the clustering growth (clusters, residuals, estimated cost) of the space-time kd-tree
//! on each procedural scene, and the measured triangle tests and traversal steps per camera ray
//! (with `--features stats`) for forced cluster counts: the measurements behind its termination
//! rule. `cargo run --release --features stats --example spacetime_growth [TRIANGLES]`

use dynray::accel::spacetime::{ClusterParams, SpaceTimeKd, SpaceTimeParams};
use dynray::accel::{Accel, Scratch};
use dynray::math::Ray;
use dynray::scene::procedural::Procedural;

fn main() -> dynray::Result<()> {
    let n = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(6000);
    for p in Procedural::ALL {
        let scene = p.build(n, 1)?;
        let st = SpaceTimeKd::build(
            &scene,
            SpaceTimeParams {
                sampled_frames: 0,
                cluster: ClusterParams {
                    record_cost: true,
                    ..ClusterParams::default()
                },
            },
        )?;
        let prep = st.prep_stats();
        println!(
            "{} ({} triangles): kept {} clusters, {:.2} s decomposition",
            scene.name,
            scene.triangle_count(),
            st.cluster_count(),
            prep.decompose_s
        );
        for g in &prep.history {
            println!(
                "  {:3} clusters  max residual {:.4}  mean {:.5}  cost {:.0}",
                g.clusters, g.max_residual, g.mean_residual, g.cost
            );
        }
        // Forced cluster counts: measured cost per ray at a middle frame.
        let t = scene.frame_time(scene.frame_count() / 2);
        let mut frame = scene.frame();
        scene.evaluate(t, &mut frame);
        let b = scene.camera.at(t).basis(64, 64);
        let rays: Vec<Ray> = (0..64 * 64)
            .map(|i| Ray::new(b.eye, b.dir(i % 64, i / 64)))
            .collect();
        for k in [1usize, 4, 8, 16, 32] {
            let params = SpaceTimeParams {
                sampled_frames: 0,
                cluster: ClusterParams {
                    max_clusters: k,
                    patience: usize::MAX,
                    residual_tol: 0.0,
                    select_lowest_cost: false,
                    record_cost: true,
                    ..ClusterParams::default()
                },
            };
            let mut st = SpaceTimeKd::build(&scene, params)?;
            st.update(&frame)?;
            let mut s = <SpaceTimeKd as Accel>::Scratch::default();
            for r in &rays {
                st.intersect(&frame, r, &mut s);
            }
            let c = s.counters();
            let cost = st.prep_stats().history.last().map_or(0.0, |g| g.cost);
            println!(
                "  forced {:2} clusters: estimated cost {:6.0}, {:6.1} tri tests/ray, {:6.1} steps/ray",
                st.cluster_count(),
                cost,
                c.tri_tests as f64 / c.rays.max(1) as f64,
                c.steps as f64 / c.rays.max(1) as f64
            );
        }
    }
    Ok(())
}
