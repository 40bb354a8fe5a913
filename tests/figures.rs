//! The figure program draws every figure of a run, as PNG and SVG, and a report.

mod common;
use common::*;
use std::process::Command;

#[test]
fn figures_and_report_from_a_short_run() {
    let dir = temp_dir("figures");
    let text = paper_text()
        .replace("duration = 1000.0", "duration = 60.0")
        .replace("switching_ends = 800.0", "switching_ends = 40.0");
    load_text(&dir, &text).unwrap();
    let run = dir.join("run");
    let sim = Command::new(env!("CARGO_BIN_EXE_formation-sim"))
        .args(["run", dir.join("scenario.toml").to_str().unwrap(), "--out", run.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(sim.status.success(), "{}", String::from_utf8_lossy(&sim.stderr));
    let figs = Command::new(env!("CARGO_BIN_EXE_formation-figures")).arg(&run).output().unwrap();
    assert!(figs.status.success(), "{}", String::from_utf8_lossy(&figs.stderr));
    let out = run.join("figures");
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    let names: Vec<&str> = report.lines().filter_map(|l| l.strip_prefix("### ")).collect();
    // Figs 3–16 (+ a rudder detail), 17–20 for the baseline, and the formation error.
    assert_eq!(names.len(), 20, "{names:?}");
    for name in names {
        let png = std::fs::read(out.join(format!("{name}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{name}.png");
        assert!(png.len() > 20_000, "{name}.png is only {} bytes", png.len());
        let svg = std::fs::read_to_string(out.join(format!("{name}.svg"))).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("<polyline"), "{name}.svg has no lines");
    }
    assert!(
        report.contains("| pd | 1 |") && report.contains("| baseline | 1 |"),
        "report carries both controllers' metrics"
    );
}

#[test]
fn missing_run_folder_is_one_line_error() {
    let out = Command::new(env!("CARGO_BIN_EXE_formation-figures")).arg("/nonexistent-run").output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(stderr.lines().count(), 1);
    assert!(stderr.contains("holds no pd/auv0.csv"), "{stderr}");
}
