//! kd-tree build time against triangle count (issue 5: show N log N growth).
//!
//! `cargo run --release --example kd_build_scaling -- [SCENE] [SIZES] [PRESET] [REPS] [THREADS]`
//!
//! * SCENE: wave, marbles, twister (default twister);
//! * SIZES: comma-separated triangle counts (default 10000,30000,100000,300000,1000000);
//! * PRESET: `default` (Wald–Havran, perfect splits), `fast` ([`KdParams::fast`], perfect
//!   splits) or `fast-box` (`fast` with box clipping); default `default`;
//!   or `kt=K,base=B,slope=S,par=P` (the default parameters with these changed);
//! * REPS: rebuilds per size (buffers reused, as per frame; the best is printed), default 3;
//! * THREADS: rayon threads (default 2).
//!
//! Prints a markdown table: ms per build, `ns / (N log2 N)` (roughly constant for N log N
//! growth), nodes, references per triangle and depth.

use dynray::procedural::Procedural;
use dynray::{KdParams, KdTree, TriangleBoxPrims, TrianglePrims};
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let scene = match args.first().map(String::as_str).unwrap_or("twister") {
        "wave" => Procedural::Wave,
        "marbles" => Procedural::Marbles,
        "twister" => Procedural::Twister,
        other => return Err(format!("unknown scene {other}").into()),
    };
    let sizes: Vec<usize> = args
        .get(1)
        .map(String::as_str)
        .unwrap_or("10000,30000,100000,300000,1000000")
        .split(',')
        .map(str::parse)
        .collect::<Result<_, _>>()?;
    let preset = args.get(2).map(String::as_str).unwrap_or("default");
    let (params, boxes) = match preset {
        "default" => (KdParams::default(), false),
        "fast" => (KdParams::fast(), false),
        "fast-box" => (KdParams::fast(), true),
        custom => (custom_params(custom)?, false),
    };
    let reps: usize = args.get(3).map(|s| s.parse()).transpose()?.unwrap_or(3);
    let threads: usize = args.get(4).map(|s| s.parse()).transpose()?.unwrap_or(2);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    println!("scene {scene:?}, preset {preset}, {threads} thread(s), best of {reps}\n");
    println!("| triangles | build ms | ns/(N log2 N) | nodes | refs/tri | depth |");
    println!("|---:|---:|---:|---:|---:|---:|");
    for &n in &sizes {
        let sc = scene.build(n, 1)?;
        let mut frame = sc.frame();
        sc.evaluate(0.5 * (sc.time_range().0 + sc.time_range().1), &mut frame);
        let mut tree = KdTree::new();
        let mut best = f64::INFINITY;
        let mut st = None;
        for _ in 0..reps.max(1) {
            let t = Instant::now();
            let r = pool.install(|| {
                if boxes {
                    tree.rebuild(&TriangleBoxPrims(&frame), &params)
                } else {
                    tree.rebuild(&TrianglePrims(&frame), &params)
                }
            })?;
            best = best.min(t.elapsed().as_secs_f64());
            st = Some(r);
        }
        let Some(st) = st else { continue };
        let tris = frame.len() as f64;
        println!(
            "| {} | {:.1} | {:.1} | {} | {:.2} | {} |",
            frame.len(),
            best * 1e3,
            best * 1e9 / (tris * tris.log2()),
            st.nodes,
            st.refs as f64 / tris,
            st.depth
        );
    }
    Ok(())
}

/// `kt=K,base=B,slope=S,par=P` (any subset) over the default parameters.
fn custom_params(spec: &str) -> Result<KdParams, Box<dyn std::error::Error>> {
    let mut p = KdParams::default();
    for kv in spec.split(',') {
        let (k, v) = kv.split_once('=').ok_or(format!("unknown preset {spec}"))?;
        let v: f32 = v.parse()?;
        match k {
            "kt" => p.k_t = v,
            "base" => p.depth_base = v,
            "slope" => p.depth_slope = v,
            "par" => p.parallel_min = v as usize,
            _ => return Err(format!("unknown parameter {k}").into()),
        }
    }
    Ok(p)
}
