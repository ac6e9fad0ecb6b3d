//! `dynray bench --suite LIST`: the real-scene suite, the judge of every speed claim. Runs each
//! scene of a list file at each size with the same structures, then writes one summary
//! (`summary.md`, `summary.csv`, `summary.json`) beside one full report per scene and size.
//!
//! A list file holds one scene per line, `NAME SCENE [bench options]` (`#` starts a comment; the
//! SCENE path is relative to the list file's folder), and optionally one line
//! `structures: a,b,c` naming the default structures of the suite. A line's own options
//! (`--frames`, `--clip`, `--triangles`, `--check-rays`, `--structures`, `--fit`, ...) are those
//! of `dynray bench` and win over the suite's. The summary's figures: per scene, size and
//! structure the frame, update and trace ms, frame ÷ Embree's best per-frame mode (the faster
//! frame of `embree-low-16`, `embree-refit-16` and the instanced `embree-inst-16`, when built
//! with `--features embree`), trace ÷
//! the oracle floor, the hit %, the sampled disagreements; per structure the geometric mean of
//! both ratios; and for the default structure (the list's first) the 1-thread ÷ 2-thread frame
//! ratio when `--scaling` is given.

use crate::bench::{self, BenchArgs};
use anyhow::{bail, Context, Result};
use clap::Parser;
use dynray::report::Report;
use dynray::AccelKind;
use std::fmt::Write as _;
use std::path::Path;

/// One line of a list file, parsed with `dynray bench`'s own options.
#[derive(Parser, Debug)]
#[command(no_binary_name = true)]
struct Line {
    #[command(flatten)]
    bench: BenchArgs,
}

/// A scene of the suite.
#[derive(Debug)]
struct Entry {
    name: String,
    args: BenchArgs,
    /// The line's own `--sizes` (replaces the suite's for this scene), if it names one.
    sizes: Option<String>,
    /// Line number in the list file (for errors).
    line: usize,
}

/// A parsed list file.
#[derive(Debug)]
struct List {
    structures: Option<String>,
    entries: Vec<Entry>,
}

fn parse_list(path: &Path) -> Result<List> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("--suite {}: cannot read the list", path.display()))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut list = List {
        structures: None,
        entries: Vec::new(),
    };
    for (i, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        if let Some(s) = line.strip_prefix("structures:") {
            list.structures = Some(s.trim().to_string());
            continue;
        }
        let words: Vec<&str> = line.split_whitespace().collect();
        let [name, scene, rest @ ..] = words.as_slice() else {
            bail!(
                "{}:{}: expected `NAME SCENE [options]`",
                path.display(),
                i + 1
            );
        };
        let mut argv = vec![resolve(dir, scene)];
        argv.extend(rest.iter().map(|s| s.to_string()));
        let parsed = Line::try_parse_from(&argv)
            .map_err(|e| anyhow::anyhow!("{}:{}: {}", path.display(), i + 1, e.render()))?;
        let sizes = rest
            .iter()
            .any(|w| *w == "--sizes" || w.starts_with("--sizes="))
            .then(|| parsed.bench.sizes.clone());
        list.entries.push(Entry {
            name: name.to_string(),
            args: parsed.bench,
            sizes,
            line: i + 1,
        });
    }
    if list.entries.is_empty() {
        bail!("--suite {}: the list names no scene", path.display());
    }
    Ok(list)
}

/// A scene path relative to the list's folder; built-in scene names stay as they are.
fn resolve(dir: &Path, scene: &str) -> String {
    if dynray::procedural::Procedural::from_name(scene).is_some() {
        return scene.to_string();
    }
    let p = Path::new(scene);
    if p.is_absolute() {
        scene.to_string()
    } else {
        dir.join(p).to_string_lossy().into_owned()
    }
}

/// One measured scene at one size.
struct Measured {
    scene: String,
    size: String,
    report: Report,
    /// Default structure's frame ms on 1 thread over its frame ms on the suite's threads.
    scaling: Option<f64>,
    /// X/Y frame rates per structure (`--shade full`).
    xy: Vec<crate::xy::XyRow>,
}

/// Options of the suite run (from the `bench` command line).
pub struct SuiteRun<'a> {
    pub list: &'a Path,
    pub sizes: &'a str,
    pub threads: Option<usize>,
    pub structures: Option<&'a str>,
    pub only: Option<&'a str>,
    pub scaling: bool,
    /// Also measure the X/Y frame rates (`--shade full`).
    pub full: bool,
    pub out: &'a Path,
}

/// Runs the suite and writes its summary.
pub fn run(s: SuiteRun) -> Result<()> {
    let list = parse_list(s.list)?;
    let sizes: Vec<&str> = s.sizes.split(',').map(str::trim).collect();
    for size in &sizes {
        crate::args::parse_size(size)?;
    }
    let default_structures = s.structures.map(str::to_string).or(list.structures.clone());
    let only: Option<Vec<&str>> = s.only.map(|o| o.split(',').map(str::trim).collect());
    let mut measured = Vec::new();
    let mut skipped = Vec::new();
    for e in &list.entries {
        if only.as_ref().is_some_and(|o| !o.contains(&e.name.as_str())) {
            continue;
        }
        let scene_path = e.args.scene.scene.clone().unwrap_or_default();
        if dynray::procedural::Procedural::from_name(&scene_path).is_none()
            && !Path::new(&scene_path).exists()
        {
            eprintln!("suite: {} skipped: {scene_path} not found", e.name);
            skipped.push((e.name.clone(), format!("{scene_path} not found")));
            continue;
        }
        let own: Option<Vec<&str>> = e
            .sizes
            .as_deref()
            .map(|s| s.split(',').map(str::trim).collect());
        for size in own.as_ref().unwrap_or(&sizes) {
            crate::args::parse_size(size)
                .with_context(|| format!("suite line {} ({}): --sizes", e.line, e.name))?;
            eprintln!("suite: {} at {size}", e.name);
            let m = measure(e, size, &s, default_structures.as_deref())
                .with_context(|| format!("suite line {} ({}) at {size}", e.line, e.name))?;
            measured.push(m);
        }
    }
    std::fs::create_dir_all(s.out).with_context(|| format!("creating {}", s.out.display()))?;
    let sum = Summary {
        measured: &measured,
        skipped: &skipped,
    };
    for (name, text) in [
        ("summary.md", sum.markdown()),
        ("summary.csv", sum.csv()),
        ("summary.json", sum.json()),
    ] {
        let p = s.out.join(name);
        std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))?;
    }
    print!("{}", sum.markdown());
    println!(
        "\nwrote {}/summary.md, summary.csv, summary.json",
        s.out.display()
    );
    Ok(())
}

fn measure(e: &Entry, size: &str, s: &SuiteRun, structures: Option<&str>) -> Result<Measured> {
    let mut args = e.args.clone();
    args.size = size.to_string();
    args.threads = s.threads.or(args.threads);
    if args.structures.is_none() {
        args.structures = structures.map(str::to_string);
    }
    args.out = s.out.join(format!("{}-{size}", e.name));
    let prepared = bench::prepare(&args)?;
    let report = bench::measure(&prepared, args.threads)?;
    report
        .write_all(&args.out, true)
        .with_context(|| format!("writing {}", args.out.display()))?;
    let scaling = if s.scaling {
        let default = &prepared.kinds[..1];
        let one = bench::measure_kinds(&prepared, default, Some(1))?;
        let full = report.rows.first().map(|r| r.frame_ms());
        match (one.rows.first().map(|r| r.frame_ms()), full) {
            (Some(a), Some(b)) if b > 0.0 => Some(a / b),
            _ => None,
        }
    } else {
        None
    };
    let xy = if s.full {
        crate::xy::measure(&prepared, args.threads)?
    } else {
        Vec::new()
    };
    Ok(Measured {
        scene: e.name.clone(),
        size: size.to_string(),
        report,
        scaling,
        xy,
    })
}

struct Summary<'a> {
    measured: &'a [Measured],
    skipped: &'a [(String, String)],
}

/// One structure's figures on one scene and size.
struct Cell {
    structure: String,
    frame: f64,
    update: f64,
    trace: f64,
    x_embree: Option<f64>,
    x_oracle: Option<f64>,
    disagreements: u64,
    checked: u64,
}

fn is_embree(name: &str) -> bool {
    name.starts_with("embree")
}

impl Measured {
    /// Embree's best per-frame mode: the faster frame of its 16-ray rows.
    fn embree_best(&self) -> Option<(String, f64)> {
        self.report
            .embree16()
            .map(|r| (r.structure.clone(), r.frame_ms()))
    }

    fn cells(&self) -> Vec<Cell> {
        let best = self.embree_best();
        let camera_rays = self.report.config.width as u64 * self.report.config.height as u64;
        self.report
            .rows
            .iter()
            .map(|r| Cell {
                structure: r.structure.clone(),
                frame: r.frame_ms(),
                update: r.update_ms,
                trace: r.trace_ms,
                // Rows of other rays (the shadow-ray knobs) have no frame to compare.
                x_embree: best
                    .as_ref()
                    .filter(|b| b.1 > 0.0 && r.rays_per_frame == camera_rays)
                    .map(|b| r.frame_ms() / b.1),
                x_oracle: self.report.ratio_oracle(r),
                disagreements: r.tally.disagreements(),
                checked: r.tally.rays,
            })
            .collect()
    }

    fn hit_pct(&self) -> Option<f64> {
        self.report.oracle.map(|o| 100.0 * o.hit_fraction)
    }

    /// Our fastest structure that agrees with the reference on every sampled ray.
    fn best_ours(&self) -> Option<Cell> {
        self.cells()
            .into_iter()
            .filter(|c| !is_embree(&c.structure) && c.disagreements == 0)
            // An inexact knob that happened to agree on the checked rays is not a candidate.
            .filter(|c| AccelKind::parse(&c.structure).is_ok_and(|k| k.is_exact()))
            .filter(|c| !c.structure.starts_with("obvhs"))
            .min_by(|a, b| a.frame.total_cmp(&b.frame))
    }
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "–".to_string(), |x| format!("{x:.digits$}"))
}

fn geomean(v: &[f64]) -> Option<f64> {
    let v: Vec<f64> = v.iter().copied().filter(|x| *x > 0.0).collect();
    (!v.is_empty()).then(|| (v.iter().map(|x| x.ln()).sum::<f64>() / v.len() as f64).exp())
}

impl Summary<'_> {
    fn markdown(&self) -> String {
        let mut s = String::from("# Real-scene suite\n\n");
        let threads = self.measured.first().map_or(0, |m| m.report.threads);
        let _ = writeln!(
            s,
            "{threads} threads; frame = per-frame update + trace (ms, mean per frame); \
             `x embree` = frame ÷ Embree's best per-frame mode (16-ray packets, LOW rebuild or \
             refit); `x oracle` = trace ÷ the oracle floor.\n"
        );
        s.push_str("## Best structure per scene\n\n");
        s.push_str(
            "| scene | size | triangles | hit % | best of ours | frame ms | Embree best | frame ms | x embree | x oracle | 1t/2t |\n\
             |---|---|---:|---:|---|---:|---|---:|---:|---:|---:|\n",
        );
        for m in self.measured {
            let best = m.best_ours();
            let eb = m.embree_best();
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                m.scene,
                m.size,
                m.report.triangles,
                opt(m.hit_pct(), 0),
                best.as_ref().map_or("–", |c| c.structure.as_str()),
                opt(best.as_ref().map(|c| c.frame), 2),
                eb.as_ref().map_or("–", |e| e.0.as_str()),
                opt(eb.as_ref().map(|e| e.1), 2),
                opt(best.as_ref().and_then(|c| c.x_embree), 2),
                opt(best.as_ref().and_then(|c| c.x_oracle), 2),
                opt(m.scaling, 2),
            );
        }
        if self.measured.iter().any(|m| !m.xy.is_empty()) {
            s.push_str(
                "\n## X (ray casting) and Y (+ shading + hard shadows), fastest Y of ours\n\n",
            );
            s.push_str("| scene | size | structure | X fps | Y fps | Y / X | shadow Mrays/s |\n|---|---|---|---:|---:|---:|---:|\n");
            for m in self.measured {
                if let Some(r) = crate::xy::best(&m.xy) {
                    let _ = writeln!(
                        s,
                        "| {} | {} | `{}` | {:.1} | {:.1} | {:.2} | {} |",
                        m.scene,
                        m.size,
                        r.structure,
                        r.x_fps(),
                        r.y_fps(),
                        r.y_fps() / r.x_fps(),
                        opt(r.shadow_mrays(), 1)
                    );
                }
            }
        }
        s.push_str("\n## Every structure\n\n");
        s.push_str(
            "| scene | size | structure | frame ms | update ms | trace ms | x embree | x oracle | disagreements |\n\
             |---|---|---|---:|---:|---:|---:|---:|---:|\n",
        );
        for m in self.measured {
            for c in m.cells() {
                let _ = writeln!(
                    s,
                    "| {} | {} | `{}` | {:.2} | {:.2} | {:.2} | {} | {} | {}{} |",
                    m.scene,
                    m.size,
                    c.structure,
                    c.frame,
                    c.update,
                    c.trace,
                    opt(c.x_embree, 2),
                    opt(c.x_oracle, 2),
                    c.disagreements,
                    if c.disagreements > 0 {
                        " **DISAGREES**"
                    } else {
                        ""
                    }
                );
            }
        }
        s.push_str("\n## Geometric means per structure\n\n| structure | scenes | x embree | x oracle |\n|---|---:|---:|---:|\n");
        for (name, xe, xo) in self.geomeans() {
            let _ = writeln!(
                s,
                "| `{name}` | {} | {} | {} |",
                xo.len().max(xe.len()),
                opt(geomean(&xe), 2),
                opt(geomean(&xo), 2)
            );
        }
        if !self.skipped.is_empty() {
            s.push_str("\nSkipped:\n");
            for (n, why) in self.skipped {
                let _ = writeln!(s, "- {n}: {why}");
            }
        }
        s
    }

    /// Per structure (in first-seen order): its `x embree` and `x oracle` over every scene/size.
    fn geomeans(&self) -> Vec<(String, Vec<f64>, Vec<f64>)> {
        let mut out: Vec<(String, Vec<f64>, Vec<f64>)> = Vec::new();
        for m in self.measured {
            for c in m.cells() {
                let i = match out.iter().position(|o| o.0 == c.structure) {
                    Some(i) => i,
                    None => {
                        out.push((c.structure.clone(), Vec::new(), Vec::new()));
                        out.len() - 1
                    }
                };
                out[i].1.extend(c.x_embree);
                out[i].2.extend(c.x_oracle);
            }
        }
        out
    }

    fn csv(&self) -> String {
        let mut s = String::from(
            "scene,size,triangles,hit_pct,structure,frame_ms,update_ms,trace_ms,x_embree_best,x_oracle,checked_rays,disagreements,scaling_1t_over_nt\n",
        );
        for m in self.measured {
            for (i, c) in m.cells().iter().enumerate() {
                let _ = writeln!(
                    s,
                    "{},{},{},{},{},{:.3},{:.3},{:.3},{},{},{},{},{}",
                    m.scene,
                    m.size,
                    m.report.triangles,
                    opt(m.hit_pct(), 2),
                    c.structure,
                    c.frame,
                    c.update,
                    c.trace,
                    opt(c.x_embree, 3),
                    opt(c.x_oracle, 3),
                    c.checked,
                    c.disagreements,
                    if i == 0 {
                        opt(m.scaling, 3)
                    } else {
                        "–".into()
                    }
                );
            }
        }
        s
    }

    fn json(&self) -> String {
        let scenes: Vec<serde_json::Value> = self
            .measured
            .iter()
            .map(|m| {
                let rows: Vec<serde_json::Value> = m
                    .cells()
                    .iter()
                    .map(|c| {
                        serde_json::json!({
                            "structure": c.structure,
                            "frame_ms": c.frame,
                            "update_ms": c.update,
                            "trace_ms": c.trace,
                            "x_embree_best": c.x_embree,
                            "x_oracle": c.x_oracle,
                            "checked_rays": c.checked,
                            "disagreements": c.disagreements,
                        })
                    })
                    .collect();
                serde_json::json!({
                    "scene": m.scene,
                    "size": m.size,
                    "triangles": m.report.triangles,
                    "hit_pct": m.hit_pct(),
                    "embree_best": m.embree_best().map(|e| e.0),
                    "best_ours": m.best_ours().map(|c| c.structure),
                    "scaling_1t_over_nt": m.scaling,
                    "rows": rows,
                })
            })
            .collect();
        let means: Vec<serde_json::Value> = self
            .geomeans()
            .into_iter()
            .map(|(n, xe, xo)| {
                serde_json::json!({"structure": n, "geomean_x_embree_best": geomean(&xe), "geomean_x_oracle": geomean(&xo)})
            })
            .collect();
        let skipped: Vec<serde_json::Value> = self
            .skipped
            .iter()
            .map(|(n, w)| serde_json::json!({"scene": n, "why": w}))
            .collect();
        serde_json::to_string_pretty(&serde_json::json!({
            "scenes": scenes,
            "geomeans": means,
            "skipped": skipped,
        }))
        .unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn list_lines_parse_with_bench_options() {
        let dir = tempfile_dir();
        let p = dir.join("suite.txt");
        std::fs::write(
            &p,
            "# comment\nstructures: grid-cgt,kdtree\n\nhorse ../x/horse --frames 0..2 # trailing\ntw twister --triangles 5000\n",
        )
        .unwrap();
        let l = parse_list(&p).unwrap();
        assert_eq!(l.structures.as_deref(), Some("grid-cgt,kdtree"));
        assert_eq!(l.entries.len(), 2);
        assert_eq!(l.entries[0].args.frames, "0..2");
        assert!(l.entries[0]
            .args
            .scene
            .scene
            .as_deref()
            .unwrap()
            .ends_with("x/horse"));
        assert_eq!(l.entries[1].args.scene.scene.as_deref(), Some("twister"));
        assert_eq!(l.entries[1].args.scene.triangles, 5000);
        assert_eq!(l.entries[0].sizes, None);
        std::fs::write(&p, "f twister --sizes 64x64,32x32\n").unwrap();
        let l = parse_list(&p).unwrap();
        assert_eq!(l.entries[0].sizes.as_deref(), Some("64x64,32x32"));
        std::fs::write(&p, "lonely\n").unwrap();
        assert!(parse_list(&p).is_err());
        std::fs::write(&p, "x twister --bogus 3\n").unwrap();
        let e = parse_list(&p).unwrap_err().to_string();
        assert!(e.contains(":1:"), "{e}");
    }

    #[test]
    fn geomean_of_ratios() {
        assert_eq!(geomean(&[]), None);
        assert!((geomean(&[2.0, 8.0]).unwrap() - 4.0).abs() < 1e-12);
    }

    fn tempfile_dir() -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("dynray-suite-test-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }
}
