//! `dynray bench` and the report: files written, CSV shape, one row per structure, disagreeing
//! structures flagged rather than hidden.

use dynray::procedural::Procedural;
use dynray::report::{run_structure, BenchConfig, Fixture, Report, CSV_HEADER};
use dynray::Frame;
use dynray::{Accel, AccelKind, BruteF32, Counters, UpdateStats};
use dynray::{Hit, Ray};
use std::path::Path;
use std::process::Command;

fn bench(args: &[&str], out: &Path) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_dynray"))
        .arg("bench")
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .expect("running dynray");
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "dynray bench failed: {}\n{stdout}",
        String::from_utf8_lossy(&o.stderr)
    );
    stdout
}

/// Parses the CSV: checks every line has the header's column count, returns the rows as fields.
fn parse_csv(text: &str) -> Vec<Vec<String>> {
    let mut lines = text.lines();
    let header = lines.next().expect("header");
    assert_eq!(header, CSV_HEADER);
    let cols = header.split(',').count();
    lines
        .map(|l| {
            let f: Vec<String> = l.split(',').map(str::to_string).collect();
            assert_eq!(f.len(), cols, "bad CSV line `{l}`");
            // Numeric columns parse as numbers (or `-` when not measured).
            for v in &f[2..8] {
                assert!(v == "-" || v.parse::<f64>().is_ok(), "`{v}` in `{l}`");
            }
            assert!(f[18] == "true" || f[18] == "false", "`{l}`");
            f
        })
        .collect()
}

#[test]
fn bench_writes_all_files_with_one_row_per_structure() {
    let dir = tempfile::tempdir().expect("tempdir");
    let stdout = bench(
        &[
            "wave",
            "--triangles",
            "800",
            "--size",
            "32x32",
            "--frames",
            "0..2",
            "--check-rays",
            "300",
            "--threads",
            "2",
            "--structures",
            "brute,brute-mt,obvhs-rebuild,obvhs-cwbvh",
            "--json",
        ],
        dir.path(),
    );
    for f in [
        "report.csv",
        "report.md",
        "speed-vs-error.svg",
        "report.json",
    ] {
        let p = dir.path().join(f);
        assert!(
            p.metadata().map(|m| m.len() > 0).unwrap_or(false),
            "{f} missing"
        );
    }
    let csv = std::fs::read_to_string(dir.path().join("report.csv")).expect("csv");
    let rows = parse_csv(&csv);
    let names: Vec<&str> = rows.iter().map(|r| r[0].as_str()).collect();
    assert_eq!(
        names,
        [
            "brute",
            "brute-mt",
            "obvhs-rebuild",
            "obvhs-cwbvh",
            "oracle"
        ]
    );
    for r in &rows[..4] {
        assert_eq!(r[8], "600", "two frames x 300 checked rays: {r:?}");
        assert_eq!(r[18], "false", "an exact structure was flagged: {r:?}");
    }
    let svg = std::fs::read_to_string(dir.path().join("speed-vs-error.svg")).expect("svg");
    assert!(svg.starts_with("<svg") && svg.contains("obvhs-rebuild"));
    let json: serde_json::Value = serde_json::from_str(&stdout).expect("json on stdout");
    assert_eq!(json["rows"].as_array().map(Vec::len), Some(4));
    assert_eq!(json["threads"], 2);
    let md = std::fs::read_to_string(dir.path().join("report.md")).expect("md");
    assert!(md.contains("| obvhs-cwbvh |") && md.contains("oracle floor"));
}

#[test]
fn bench_runs_every_kind_by_default_and_says_why_it_skips_brute_force() {
    let dir = tempfile::tempdir().expect("tempdir");
    let stdout = bench(
        &[
            "marbles",
            "--triangles",
            "600",
            "--size",
            "24x24",
            "--frames",
            "1",
            "--check-rays",
            "100",
            "--brute-max-work",
            "1000",
        ],
        dir.path(),
    );
    let rows = parse_csv(&std::fs::read_to_string(dir.path().join("report.csv")).expect("csv"));
    let timed: Vec<&str> = rows.iter().map(|r| r[0].as_str()).collect();
    for k in AccelKind::ALL {
        let brute = dynray::report::is_brute_force(*k);
        assert_eq!(
            timed.contains(&k.name()),
            !brute,
            "{} in {timed:?}",
            k.name()
        );
        if brute {
            assert!(
                stdout.contains(&format!("`{}`: brute force", k.name())),
                "no reason for skipping {}:\n{stdout}",
                k.name()
            );
        }
    }
}

#[test]
fn bench_rejects_bad_arguments() {
    for args in [
        &["--size", "0x10"][..],
        &["--structures", "nonesuch"],
        &["--threads", "0"],
        &["--frames", "5000..5001"],
    ] {
        let o = Command::new(env!("CARGO_BIN_EXE_dynray"))
            .arg("bench")
            .arg("wave")
            .args(["--triangles", "200"])
            .args(args)
            .output()
            .expect("running dynray");
        assert!(!o.status.success(), "{args:?} was accepted");
    }
}

/// A test-only broken structure: the watertight brute force, but it loses every hit on a
/// triangle with an odd index.
#[derive(Default)]
struct Lossy(BruteF32);

impl Accel for Lossy {
    type Scratch = Counters;
    fn name(&self) -> String {
        "lossy".into()
    }
    fn update(&mut self, frame: &Frame) -> dynray::Result<UpdateStats> {
        self.0.update(frame)
    }
    fn intersect(&self, frame: &Frame, ray: &Ray, s: &mut Counters) -> Option<Hit> {
        self.0
            .intersect(frame, ray, s)
            .filter(|h| h.tri.is_multiple_of(2))
    }
}

#[test]
fn a_disagreeing_structure_is_flagged_and_not_used_for_the_oracle() {
    let scene = Procedural::Twister.build(1000, 2).expect("scene");
    let mut config = BenchConfig::new("twister");
    config.width = 32;
    config.height = 32;
    config.frames = vec![0, 3];
    config.check_rays = 400;
    let fixture = Fixture::new(&scene, &config).expect("fixture");
    let mut report = Report::empty(scene.triangle_count(), config.clone());
    let (bad, hits) = run_structure(Lossy::default(), &fixture, &config, true).expect("run");
    assert!(hits.is_some());
    assert!(bad.flagged(), "{:?}", bad.tally);
    assert!(bad.tally.hit_miss() > 0);
    report.push(bad);
    let (good, _) = run_structure(BruteF32::default(), &fixture, &config, false).expect("run");
    assert!(!good.flagged(), "{:?}", good.tally);
    report.push(good);
    let rows = parse_csv(&report.to_csv());
    assert_eq!(rows.len(), 2);
    assert_eq!(
        (rows[0][0].as_str(), rows[0][18].as_str()),
        ("lossy", "true")
    );
    assert_eq!(rows[1][18], "false");
    let md = report.to_markdown();
    assert!(md.contains("**DISAGREES**"), "{md}");
    assert!(md.contains("Structures that disagree with the reference"));
    let dir = tempfile::tempdir().expect("tempdir");
    report.write_all(dir.path(), true).expect("write");
    let svg = std::fs::read_to_string(dir.path().join("speed-vs-error.svg")).expect("svg");
    assert!(svg.contains("lossy"));

    // Report::run never takes the oracle's triangles from a structure that disagrees.
    let r = Report::run(
        &scene,
        &[AccelKind::BruteMt, AccelKind::ObvhsRefit],
        &config,
    )
    .expect("run");
    let src = r.rows.iter().find(|row| row.structure == r.oracle_source);
    assert!(src.is_some_and(|row| !row.flagged()), "{}", r.oracle_source);
    assert!(r
        .oracle
        .is_some_and(|o| o.trace_ms > 0.0 && o.hit_fraction > 0.0));
}
