//! The speed-against-error plot as hand-written SVG: speed (Mrays/s of trace time, x, linear)
//! against the rate of each disagreement class (y, log scale), with the rows that agree on every
//! checked ray drawn on a separate baseline labelled `0` below the log axis. One colour per class
//! ([`CLASSES`]); each structure's total disagreement rate is a black ring with its label, placed
//! greedily where it overlaps no other label (with a leader line when moved away from its point).

use super::{Report, Row};
use crate::verify::Verdict;
use std::fmt::Write as _;

/// The plotted classes and their colours (edge ambiguity is rounding, drawn hollow).
pub const CLASSES: [(Verdict, &str); 6] = [
    (Verdict::Leak, "#d62728"),
    (Verdict::Hole, "#ff7f0e"),
    (Verdict::FalseHit, "#9467bd"),
    (Verdict::WrongTriangle, "#2ca02c"),
    (Verdict::TError, "#1f77b4"),
    (Verdict::EdgeAmbiguous, "#8c8c8c"),
];

const W: f64 = 1100.0;
const H: f64 = 720.0;
const LEFT: f64 = 90.0;
const RIGHT: f64 = 230.0;
const TOP: f64 = 50.0;
/// Bottom of the log area.
const LOG_BOTTOM: f64 = 460.0;
/// The zero baseline.
const ZERO_Y: f64 = 560.0;
/// The x tick labels' baseline (labels of points stay above it).
const TICK_Y: f64 = 650.0;
const FONT: f64 = 12.0;
const CHAR_W: f64 = 6.8;

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// A tick step of 1, 2 or 5 × 10ᵏ giving about `n` ticks over `0..max`.
fn nice_step(max: f64, n: f64) -> f64 {
    let raw = (max / n).max(1e-12);
    let p = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * p)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * p)
}

struct Axes {
    x_max: f64,
    dec_lo: i32,
    dec_hi: i32,
}

impl Axes {
    fn x(&self, v: f64) -> f64 {
        LEFT + (v / self.x_max).clamp(0.0, 1.0) * (W - LEFT - RIGHT)
    }
    /// y of a rate (> 0) on the log axis; `ZERO_Y` for 0.
    fn y(&self, rate: f64) -> f64 {
        if rate <= 0.0 {
            return ZERO_Y;
        }
        let f = (rate.log10() - self.dec_lo as f64) / (self.dec_hi - self.dec_lo) as f64;
        LOG_BOTTOM - f.clamp(0.0, 1.0) * (LOG_BOTTOM - TOP)
    }
}

/// Greedy label placement: boxes already taken.
struct Placer {
    boxes: Vec<[f64; 4]>,
}

impl Placer {
    fn free(&self, b: [f64; 4]) -> bool {
        b[0] >= LEFT + 2.0
            && b[2] <= W - 2.0
            && b[1] >= TOP - 10.0
            && b[3] <= TICK_Y - 16.0
            && self
                .boxes
                .iter()
                .all(|o| b[2] <= o[0] || b[0] >= o[2] || b[3] <= o[1] || b[1] >= o[3])
    }
    /// The text's top-left corner nearest to `(px, py)` (right of it first) where it fits.
    fn place(&mut self, px: f64, py: f64, w: f64) -> (f64, f64) {
        let h = FONT + 2.0;
        let mut best = (px + 8.0, py - h / 2.0);
        'search: for ring in 0..40 {
            let d = ring as f64 * (h + 1.0);
            for (dx, dy) in [
                (8.0, -h / 2.0 + d),
                (8.0, -h / 2.0 - d),
                (-8.0 - w, -h / 2.0 + d),
                (-8.0 - w, -h / 2.0 - d),
                (-w / 2.0, 8.0 + d),
                (-w / 2.0, -8.0 - h - d),
            ] {
                let (x, y) = (px + dx, py + dy);
                let b = [x, y, x + w, y + h];
                if self.free(b) {
                    best = (x, y);
                    break 'search;
                }
            }
        }
        self.boxes.push([best.0, best.1, best.0 + w, best.1 + h]);
        best
    }
}

fn class_rate(r: &Row, v: Verdict) -> f64 {
    if r.tally.rays == 0 {
        0.0
    } else {
        r.tally.count(v) as f64 / r.tally.rays as f64
    }
}

impl Report {
    /// The speed-against-error plot as an SVG document (see the module doc).
    pub fn to_svg(&self) -> String {
        let oracle_mrays = self
            .oracle
            .filter(|o| o.trace_ms > 0.0)
            .map(|o| o.rays_per_frame as f64 / (o.trace_ms * 1e3));
        // An oracle floor far right of every row would squash the rows into the left edge: past
        // 1.5× the fastest row it is marked at the edge with its figure instead.
        let rows_max = self
            .rows
            .iter()
            .map(Row::mrays_per_s)
            .fold(0.0f64, f64::max);
        let x_max = oracle_mrays
            .filter(|&m| m <= 1.5 * rows_max || rows_max <= 0.0)
            .into_iter()
            .fold(rows_max, f64::max)
            .max(1e-3)
            * 1.08;
        let rates: Vec<f64> = self
            .rows
            .iter()
            .flat_map(|r| {
                CLASSES
                    .iter()
                    .map(move |(v, _)| class_rate(r, *v))
                    .chain([r.disagreement_rate()])
            })
            .filter(|&x| x > 0.0)
            .collect();
        let lo = rates.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = rates.iter().copied().fold(0.0f64, f64::max);
        let (dec_lo, dec_hi) = if rates.is_empty() {
            (-6, -2)
        } else {
            let a = lo.log10().floor() as i32;
            let b = (hi.log10().ceil() as i32).max(a + 1).min(0);
            (a.min(b - 1), b)
        };
        let ax = Axes {
            x_max,
            dec_lo,
            dec_hi,
        };
        let mut s = String::new();
        let _ = writeln!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" viewBox="0 0 {W} {H}" font-family="sans-serif" font-size="{FONT}">"#
        );
        let _ = writeln!(s, r#"<rect width="{W}" height="{H}" fill="white"/>"#);
        let c = &self.config;
        let _ = writeln!(
            s,
            r#"<text x="{}" y="28" font-size="17" text-anchor="middle">{}: {} tris, {}x{}, {} frame(s), {} thread(s): speed against error</text>"#,
            W / 2.0,
            esc(&c.scene_name),
            self.triangles,
            c.width,
            c.height,
            c.frames.len(),
            self.threads
        );
        self.svg_axes(&mut s, &ax);
        if let Some(m) = oracle_mrays.filter(|&m| m > x_max) {
            let _ = writeln!(
                s,
                r#"<text x="{:.1}" y="{}" fill="blue" text-anchor="end">oracle floor: {m:.1} Mrays/s →</text>"#,
                W - RIGHT - 4.0,
                TOP + 12.0
            );
        } else if let Some(m) = oracle_mrays {
            let x = ax.x(m);
            let _ = writeln!(
                s,
                r#"<line x1="{x:.1}" y1="{TOP}" x2="{x:.1}" y2="{ZERO_Y}" stroke="blue" stroke-width="1.5" stroke-dasharray="6,4"/><text x="{:.1}" y="{}" fill="blue" text-anchor="end">oracle floor</text>"#,
                x - 4.0,
                TOP + 12.0
            );
        }
        let mut placer = Placer {
            boxes: vec![[W - RIGHT + 8.0, TOP - 5.0, W, TOP + 10.0 + 22.0 * 7.0]],
        };
        // Points first (their boxes keep labels off them), then labels.
        let mut pts = Vec::new();
        for r in &self.rows {
            let x = ax.x(r.mrays_per_s());
            let total = r.disagreement_rate();
            let yt = ax.y(total);
            for (v, col) in CLASSES {
                let rate = class_rate(r, v);
                if rate <= 0.0 {
                    continue;
                }
                let y = ax.y(rate);
                if v == Verdict::EdgeAmbiguous {
                    let _ = writeln!(
                        s,
                        r#"<rect x="{:.1}" y="{:.1}" width="8" height="8" fill="none" stroke="{col}" stroke-width="1.5"/>"#,
                        x - 4.0,
                        y - 4.0
                    );
                } else {
                    let _ = writeln!(
                        s,
                        r#"<line x1="{x:.1}" y1="{y:.1}" x2="{x:.1}" y2="{yt:.1}" stroke="{col}" stroke-width="1"/><circle cx="{x:.1}" cy="{y:.1}" r="4.5" fill="{col}"/>"#
                    );
                }
                placer.boxes.push([x - 5.0, y - 5.0, x + 5.0, y + 5.0]);
            }
            let ring = if total > 0.0 { "black" } else { "#444" };
            let _ = writeln!(
                s,
                r#"<circle cx="{x:.1}" cy="{yt:.1}" r="6" fill="none" stroke="{ring}" stroke-width="1.5"/>"#
            );
            placer.boxes.push([x - 6.0, yt - 6.0, x + 6.0, yt + 6.0]);
            pts.push((x, yt, r));
        }
        // Rows that disagree are labelled first (they matter most), then by speed.
        pts.sort_by(|a, b| {
            (b.2.flagged())
                .cmp(&a.2.flagged())
                .then(b.0.total_cmp(&a.0))
        });
        for (x, y, r) in pts {
            let label = r.label();
            let w = label.chars().count() as f64 * CHAR_W;
            let (lx, ly) = placer.place(x, y, w);
            let (cx, cy) = (lx.clamp(x - w, x), (ly + FONT / 2.0 + 1.0));
            if (cx - x).abs() > 10.0 || (cy - y).abs() > 10.0 {
                let ex = if lx > x { lx } else { lx + w };
                let _ = writeln!(
                    s,
                    r##"<line x1="{x:.1}" y1="{y:.1}" x2="{ex:.1}" y2="{cy:.1}" stroke="#999" stroke-width="0.7"/>"##
                );
            }
            let fill = if r.flagged() { "#a00" } else { "black" };
            let _ = writeln!(
                s,
                r#"<text x="{lx:.1}" y="{:.1}" fill="{fill}">{}</text>"#,
                ly + FONT,
                esc(&label)
            );
        }
        self.svg_legend(&mut s);
        s.push_str("</svg>\n");
        s
    }

    fn svg_axes(&self, s: &mut String, ax: &Axes) {
        let (x0, x1) = (LEFT, W - RIGHT);
        let _ = writeln!(
            s,
            r##"<rect x="{x0}" y="{TOP}" width="{}" height="{}" fill="none" stroke="#333"/>"##,
            x1 - x0,
            LOG_BOTTOM - TOP
        );
        for d in ax.dec_lo..=ax.dec_hi {
            let y = ax.y(10f64.powi(d));
            let _ = writeln!(
                s,
                r##"<line x1="{x0}" y1="{y:.1}" x2="{x1}" y2="{y:.1}" stroke="#ddd"/><text x="{}" y="{:.1}" text-anchor="end">1e{d}</text>"##,
                x0 - 6.0,
                y + 4.0
            );
        }
        // The zero baseline, apart from the log axis, with a break mark.
        let _ = writeln!(
            s,
            r##"<line x1="{x0}" y1="{ZERO_Y}" x2="{x1}" y2="{ZERO_Y}" stroke="#333"/><text x="{}" y="{}" text-anchor="end">0</text><path d="M{} {} l10 -6 M{} {} l10 -6" stroke="#333"/>"##,
            x0 - 6.0,
            ZERO_Y + 4.0,
            x0 - 5.0,
            LOG_BOTTOM + 18.0,
            x0 - 5.0,
            LOG_BOTTOM + 24.0
        );
        let _ = writeln!(
            s,
            r##"<line x1="{x0}" y1="{}" x2="{x1}" y2="{}" stroke="#333"/>"##,
            TICK_Y - 14.0,
            TICK_Y - 14.0
        );
        let step = nice_step(ax.x_max, 8.0);
        let mut v = 0.0;
        while v <= ax.x_max + 1e-9 {
            let x = ax.x(v);
            let _ = writeln!(
                s,
                r##"<line x1="{x:.1}" y1="{TOP}" x2="{x:.1}" y2="{LOG_BOTTOM}" stroke="#eee"/><line x1="{x:.1}" y1="{}" x2="{x:.1}" y2="{}" stroke="#333"/><text x="{x:.1}" y="{}" text-anchor="middle">{}</text>"##,
                TICK_Y - 14.0,
                TICK_Y - 9.0,
                TICK_Y,
                if step >= 1.0 {
                    format!("{v:.0}")
                } else {
                    format!("{v:.2}")
                }
            );
            v += step;
        }
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}" text-anchor="middle" font-size="14">speed (Mrays/s of trace time, higher is better)</text>"#,
            (x0 + x1) / 2.0,
            TICK_Y + 26.0
        );
        let _ = writeln!(
            s,
            r#"<text transform="translate(24 {}) rotate(-90)" text-anchor="middle" font-size="14">disagreement rate with the f64 reference (fraction of checked rays, log)</text>"#,
            (TOP + ZERO_Y) / 2.0
        );
    }

    fn svg_legend(&self, s: &mut String) {
        let x = W - RIGHT + 20.0;
        let mut y = TOP + 10.0;
        let _ = writeln!(
            s,
            r#"<circle cx="{x}" cy="{y}" r="6" fill="none" stroke="black" stroke-width="1.5"/><text x="{}" y="{}">all disagreements (on 0: none)</text>"#,
            x + 14.0,
            y + 4.0
        );
        for (v, col) in CLASSES {
            y += 22.0;
            if v == Verdict::EdgeAmbiguous {
                let _ = writeln!(
                    s,
                    r#"<rect x="{}" y="{}" width="8" height="8" fill="none" stroke="{col}" stroke-width="1.5"/><text x="{}" y="{}">edge-ambiguous (rounding)</text>"#,
                    x - 4.0,
                    y - 4.0,
                    x + 14.0,
                    y + 4.0
                );
            } else {
                let _ = writeln!(
                    s,
                    r#"<circle cx="{x}" cy="{y}" r="4.5" fill="{col}"/><text x="{}" y="{}">{}</text>"#,
                    x + 14.0,
                    y + 4.0,
                    v.name()
                );
            }
        }
    }
}
