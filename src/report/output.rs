//! Writing the report: CSV (one row per structure, then the oracle floor), Markdown, the SVG plot
//! of speed against disagreement rate (`plot.rs`) and JSON.

use super::{Report, Row};
use crate::error::{Error, Result};
use std::fmt::Write as _;
use std::path::Path;

/// CSV columns, in order.
pub const CSV_HEADER: &str = "structure,detail,update_ms,trace_ms,frame_ms,mrays_per_s,tri_tests_per_ray,steps_per_ray,checked_rays,holes,false_hits,leaks,wrong_triangle,t_error,edge_ambiguous,ties,max_rel_t_err,disagreement_rate,flagged,x_embree16,x_oracle";

fn opt(v: Option<f64>) -> String {
    v.map_or_else(|| "-".to_string(), |x| format!("{x:.2}"))
}

fn write(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(|e| Error::io(path, e))
}

impl Report {
    /// `trace_ms` of this row over that of Embree's 16-ray packets (> 1: slower than Embree);
    /// `None` for rows that traced other rays than the camera's (the shadow-ray rows).
    pub fn ratio_embree16(&self, row: &Row) -> Option<f64> {
        let e = self.embree16()?;
        (e.trace_ms > 0.0 && self.camera_rays(row)).then(|| row.trace_ms / e.trace_ms)
    }

    /// `trace_ms` of this row over the oracle floor's (`None` as for [`Self::ratio_embree16`]).
    pub fn ratio_oracle(&self, row: &Row) -> Option<f64> {
        let o = self.oracle?;
        (o.trace_ms > 0.0 && self.camera_rays(row)).then(|| row.trace_ms / o.trace_ms)
    }

    /// True when `row` traced one camera ray per pixel.
    fn camera_rays(&self, row: &Row) -> bool {
        row.rays_per_frame == self.config.width as u64 * self.config.height as u64
    }

    /// The report as CSV: [`CSV_HEADER`], one line per structure, then `oracle` (the floor).
    pub fn to_csv(&self) -> String {
        let mut s = String::from(CSV_HEADER);
        s.push('\n');
        for r in &self.rows {
            let t = &r.tally;
            let _ = writeln!(
                s,
                "{},{},{:.3},{:.3},{:.3},{:.3},{},{},{},{},{},{},{},{},{},{},{:.3e},{:.8},{},{},{}",
                r.structure,
                r.detail.as_deref().unwrap_or(""),
                r.update_ms,
                r.trace_ms,
                r.frame_ms(),
                r.mrays_per_s(),
                opt(r.tri_tests_per_ray),
                opt(r.steps_per_ray),
                t.rays,
                t.holes,
                t.false_hits,
                t.leaks,
                t.wrong_triangle,
                t.t_error,
                t.edge_ambiguous,
                t.ties,
                t.max_rel_t_err,
                r.disagreement_rate(),
                r.flagged(),
                opt(self.ratio_embree16(r)),
                opt(self.ratio_oracle(r)),
            );
        }
        if let Some(o) = self.oracle {
            let mrays = if o.trace_ms > 0.0 {
                o.rays_per_frame as f64 / (o.trace_ms * 1e3)
            } else {
                0.0
            };
            let _ = writeln!(
                s,
                "oracle,,0.000,{:.3},{:.3},{:.3},1.00,0.00,0,0,0,0,0,0,0,0,0.000e0,0.00000000,false,{},1.00",
                o.trace_ms,
                o.trace_ms,
                mrays,
                opt(self
                    .embree16()
                    .and_then(|e| (e.trace_ms > 0.0).then(|| o.trace_ms / e.trace_ms))),
            );
        }
        s
    }

    /// The report as a Markdown document with the table, the flags and what was skipped.
    pub fn to_markdown(&self) -> String {
        let c = &self.config;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "# dynray bench: `{}`, {} triangles, {}x{}, {} frame(s) {:?}, {} thread(s)\n",
            c.scene_name,
            self.triangles,
            c.width,
            c.height,
            c.frames.len(),
            c.frames,
            self.threads
        );
        let _ = writeln!(
            s,
            "Times are means per frame. Errors: {} checked against the f64 watertight reference, classed by `verify::compare` with the f32 kernel's derived rounding bound (`docs/verify-bounds.md`): a *hole* misses where the reference hits, a *false hit* hits where it misses, a *leak* hits another surface farther or closer than the bound allows, a *wrong tri* is another triangle at the same distance, a *t err* the right triangle at a wrong distance; *edge-amb.* (distances within the bound and the ray within the bound of an edge of both triangles) is rounding, not counted as a disagreement. `x embree16` and `x oracle` are trace-time ratios (lower is faster).{}\n",
            if c.check_rays >= (c.width as usize * c.height as usize) {
                "every ray of every frame".to_string()
            } else {
                format!("{} rays per frame (a fixed-seed sample)", c.check_rays)
            },
            if self.stats {
                " `-` under tests/ray or steps/ray: the structure does not count it (Embree; obvhs's own traversal steps)."
            } else {
                " Tests/ray and steps/ray show `-`: build with `--features stats` to count them."
            }
        );
        s.push_str("| structure | update ms | trace ms | frame ms | Mrays/s | tests/ray | steps/ray | holes | false hits | leaks | wrong tri | t err | edge-amb. | max rel t err | x embree16 | x oracle | |\n");
        s.push_str("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|\n");
        for r in &self.rows {
            let t = &r.tally;
            let _ = writeln!(
                s,
                "| {} | {:.2} | {:.2} | {:.2} | {:.2} | {} | {} | {} | {} | {} | {} | {} | {} | {:.1e} | {} | {} | {} |",
                r.label(),
                r.update_ms,
                r.trace_ms,
                r.frame_ms(),
                r.mrays_per_s(),
                opt(r.tri_tests_per_ray),
                opt(r.steps_per_ray),
                t.holes,
                t.false_hits,
                t.leaks,
                t.wrong_triangle,
                t.t_error,
                t.edge_ambiguous,
                t.max_rel_t_err,
                opt(self.ratio_embree16(r)),
                opt(self.ratio_oracle(r)),
                if r.flagged() {
                    format!(
                        "**DISAGREES** ({:.1e} of checked rays)",
                        r.disagreement_rate()
                    )
                } else {
                    String::new()
                }
            );
        }
        if let Some(o) = self.oracle {
            let _ = writeln!(
                s,
                "| *oracle floor* | - | {:.2} | {:.2} | {:.2} | 1 | 0 | - | - | - | - | - | - | - | {} | 1.00 | |",
                o.trace_ms,
                o.trace_ms,
                o.rays_per_frame as f64 / (o.trace_ms.max(1e-9) * 1e3),
                opt(self
                    .embree16()
                    .and_then(|e| (e.trace_ms > 0.0).then(|| o.trace_ms / e.trace_ms))),
            );
            let _ = writeln!(
                s,
                "\nOracle floor: each ray of the same tiles tested against only its true hit triangle (4-ray packets of a tile row set up by `RayPre4::from_dirs` and tested with `simd::intersect_tri4`, one test per distinct true triangle of the packet; misses cost the ray setup); triangles taken from `{}`; {:.1}% of rays hit.",
                self.oracle_source,
                100.0 * o.hit_fraction
            );
        }
        for r in &self.rows {
            if let Some(p) = r.preprocess_ms {
                let _ = writeln!(
                    s,
                    "\n`{}`: preprocessing {:.0} ms, once for the whole animation (before frame 0; not in the update column).",
                    r.label(), p
                );
            }
        }
        self.write_update_split(&mut s);
        if self.culls && self.rows.iter().any(|r| r.structure.starts_with("embree")) {
            s.push_str(
                "\nThis scene has single-sided or alpha-masked materials: every structure and the reference let rays through back faces and masked-out texels, but the Embree rows trace every surface double-sided and opaque, so their disagreements include those hits (`docs/culling.md`).\n",
            );
        }
        let flagged: Vec<_> = self.rows.iter().filter(|r| r.flagged()).collect();
        if !flagged.is_empty() {
            s.push_str("\n**Structures that disagree with the reference:**\n");
            for r in flagged {
                let _ = writeln!(s, "- `{}`: {}", r.label(), r.tally);
            }
        }
        if !self.skipped.is_empty() {
            s.push_str("\nNot timed:\n");
            for (k, why) in &self.skipped {
                let _ = writeln!(s, "- `{k}`: {why}");
            }
        }
        s
    }

    /// The update split of two-level rows (top level / rigid / deforming) beside the triangles
    /// updated per frame, as its own table.
    fn write_update_split(&self, s: &mut String) {
        let rows: Vec<_> = self
            .rows
            .iter()
            .filter_map(|r| r.update_split.map(|u| (r, u)))
            .collect();
        if rows.is_empty() {
            return;
        }
        s.push_str(
            "
Update split (ms per frame) and the triangles updated per frame, of ",
        );
        let _ = writeln!(
            s,
            "{} in the scene:
",
            self.triangles
        );
        s.push_str(
            "| structure | update ms | top ms | rigid ms | deforming ms | moving triangles | rigid triangles |
",
        );
        s.push_str(
            "|---|---:|---:|---:|---:|---:|---:|
",
        );
        for (r, u) in rows {
            let _ = writeln!(
                s,
                "| {} | {:.2} | {:.2} | {:.2} | {:.2} | {} | {} |",
                r.label(),
                r.update_ms,
                u.top_ms,
                u.rigid_ms,
                u.deforming_ms,
                u.moving_triangles,
                u.rigid_triangles
            );
        }
    }

    /// The report as JSON (for machines).
    pub fn to_json(&self) -> String {
        let rows: Vec<_> = self
            .rows
            .iter()
            .map(|r| {
                let t = &r.tally;
                serde_json::json!({
                    "structure": r.structure,
                    "detail": r.detail,
                    "update_ms": r.update_ms,
                    "trace_ms": r.trace_ms,
                    "frame_ms": r.frame_ms(),
                    "mrays_per_s": r.mrays_per_s(),
                    "tri_tests_per_ray": r.tri_tests_per_ray,
                    "steps_per_ray": r.steps_per_ray,
                    "memory_bytes": r.memory_bytes,
                    "preprocess_ms": r.preprocess_ms,
                    "update_split": r.update_split.map(|u| serde_json::json!({
                        "top_ms": u.top_ms,
                        "rigid_ms": u.rigid_ms,
                        "deforming_ms": u.deforming_ms,
                        "moving_triangles": u.moving_triangles,
                        "rigid_triangles": u.rigid_triangles,
                    })),
                    "checked_rays": t.rays,
                    "agree": t.agree,
                    "ties": t.ties,
                    "edge_ambiguous": t.edge_ambiguous,
                    "holes": t.holes,
                    "false_hits": t.false_hits,
                    "leaks": t.leaks,
                    "wrong_triangle": t.wrong_triangle,
                    "t_error": t.t_error,
                    "max_rel_t_err": t.max_rel_t_err,
                    "disagreement_rate": r.disagreement_rate(),
                    "flagged": r.flagged(),
                    "ratio_embree16": self.ratio_embree16(r),
                    "ratio_oracle": self.ratio_oracle(r),
                })
            })
            .collect();
        let c = &self.config;
        let v = serde_json::json!({
            "scene": c.scene_name,
            "triangles": self.triangles,
            "width": c.width,
            "height": c.height,
            "frames": c.frames,
            "threads": self.threads,
            "check_rays_per_frame": c.check_rays.min(c.width as usize * c.height as usize),
            "stats": self.stats,
            "rows": rows,
            "oracle": self.oracle.map(|o| serde_json::json!({
                "trace_ms": o.trace_ms,
                "rays_per_frame": o.rays_per_frame,
                "hit_fraction": o.hit_fraction,
                "source": self.oracle_source,
            })),
            "skipped": self.skipped.iter().map(|(k, w)| serde_json::json!({"structure": k, "reason": w})).collect::<Vec<_>>(),
        });
        serde_json::to_string_pretty(&v).unwrap_or_default()
    }

    /// Writes `report.csv`.
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        write(path, &self.to_csv())
    }

    /// Writes `report.md`.
    pub fn write_markdown(&self, path: &Path) -> Result<()> {
        write(path, &self.to_markdown())
    }

    /// Writes the speed-against-error plot ([`Report::to_svg`]).
    pub fn write_svg(&self, path: &Path) -> Result<()> {
        write(path, &self.to_svg())
    }

    /// Writes `report.csv`, `report.md` and `speed-vs-error.svg` (and `report.json` when `json`)
    /// into `dir`, creating it.
    pub fn write_all(&self, dir: &Path, json: bool) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        self.write_csv(&dir.join("report.csv"))?;
        self.write_markdown(&dir.join("report.md"))?;
        self.write_svg(&dir.join("speed-vs-error.svg"))?;
        if json {
            write(&dir.join("report.json"), &self.to_json())?;
        }
        Ok(())
    }
}
