//! Prints the clustering growth (clusters, residuals, estimated cost) of the space-time kd-tree
//! on each procedural scene, then, for a range of cluster caps (`max_clusters`, the default stop
//! rule otherwise), the clusters kept, the preprocessing time, and the measured traversal steps,
//! triangle tests and trace time per camera ray (tiles of 4-ray packets, one thread, 256² at the
//! middle frame; counts need `--features stats`): the measurements behind its termination rule.
//! `cargo run --release --features stats --example spacetime_growth [TRIANGLES] [CAPS]`
//! (`CAPS` comma-separated, default `1,4,8,16,32,64`; `-` for none).

use dynray::procedural::Procedural;
use dynray::{Accel, Scratch, TileRays};
use dynray::{ClusterParams, SpaceTimeKd, SpaceTimeParams};
use std::time::Instant;

const RES: u32 = 256;
const TILE: u32 = 32;

fn main() -> dynray::Result<()> {
    let mut args = std::env::args().skip(1);
    let n = args.next().and_then(|s| s.parse().ok()).unwrap_or(6000);
    let caps: Vec<usize> = args
        .next()
        .map(|s| s.split(',').filter_map(|x| x.parse().ok()).collect())
        .unwrap_or_else(|| vec![1, 4, 8, 16, 32, 64]);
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
                segment_frames: 0,
            },
        )?;
        let prep = st.prep_stats();
        println!(
            "{} ({} triangles, {} sampled frames): kept {} clusters, {:.2} s decomposition + {:.2} s trees, {:.2} MB",
            scene.name(),
            scene.triangle_count(),
            st.sampled_times().len(),
            st.cluster_count(),
            prep.decompose_s,
            prep.build_s,
            st.memory_bytes() as f64 / 1e6
        );
        for g in &prep.history {
            println!(
                "  {:3} clusters  max residual {:.4}  mean {:.5}  cost {:.0}",
                g.clusters, g.max_residual, g.mean_residual, g.cost
            );
        }
        // Cluster caps: measured cost per ray at a middle frame.
        let t = scene.frame_time(scene.frame_count() / 2);
        let mut frame = scene.frame();
        scene.evaluate(t, &mut frame);
        let b = scene.camera().at(t).basis(RES, RES);
        for &k in &caps {
            let params = SpaceTimeParams {
                sampled_frames: 0,
                cluster: ClusterParams {
                    max_clusters: k,
                    record_cost: true,
                    ..ClusterParams::default()
                },
                segment_frames: 0,
            };
            let mut st = SpaceTimeKd::build(&scene, params)?;
            st.update(&frame)?;
            let mut s = <SpaceTimeKd as Accel>::Scratch::default();
            let mut hits = vec![None; (TILE * TILE) as usize];
            let mut dirs = Vec::with_capacity(hits.len());
            let start = Instant::now();
            for ty in (0..RES).step_by(TILE as usize) {
                for tx in (0..RES).step_by(TILE as usize) {
                    dirs.clear();
                    dirs.extend((0..TILE * TILE).map(|i| b.dir(tx + i % TILE, ty + i / TILE)));
                    let tile = TileRays {
                        origin: b.eye,
                        dirs: &dirs,
                        width: TILE,
                        t_max: f32::INFINITY,
                    };
                    st.trace_tile(&frame, &tile, &mut hits, &mut s);
                }
            }
            let ns = start.elapsed().as_secs_f64() * 1e9 / (RES * RES) as f64;
            let c = s.counters();
            let cost = st.prep_stats().history.last().map_or(0.0, |g| g.cost);
            let prep = st.prep_stats();
            println!(
                "  cap {:3}: {:3} clusters, prep {:5.2} s, estimated cost {:6.0}, {:6.2} tri tests/ray, {:6.2} steps/ray, {:6.0} ns/ray",
                k,
                st.cluster_count(),
                prep.decompose_s + prep.build_s,
                cost,
                c.tri_tests as f64 / c.rays.max(1) as f64,
                c.steps as f64 / c.rays.max(1) as f64,
                ns
            );
        }
    }
    Ok(())
}
