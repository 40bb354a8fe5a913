//! The figure program draws every figure of a run, as PNG and SVG, and a report.

use crate::common::*;
use std::process::Command;

/// The paper scenario shortened to `duration` s (switching for two thirds of it), run
/// in-process into `<temp>/run`; returns that folder.
fn short_run(name: &str, duration: f64, extra: &[&str]) -> std::path::PathBuf {
    let dir = temp_dir(name);
    let text = paper_text()
        .replace("duration = 1000.0", &format!("duration = {duration:.1}"))
        .replace("switching_ends = 800.0", &format!("switching_ends = {:.1}", duration * 2.0 / 3.0));
    load_text(&dir, &text).unwrap();
    let run = dir.join("run");
    let sim = Command::new(env!("CARGO_BIN_EXE_formation-sim"))
        .args(["run", dir.join("scenario.toml").to_str().unwrap(), "--out", run.to_str().unwrap()])
        .args(extra)
        .output()
        .unwrap();
    assert!(sim.status.success(), "{}", String::from_utf8_lossy(&sim.stderr));
    run
}

#[test]
fn figures_and_report_from_a_short_run() {
    let run = short_run("figures", 60.0, &[]);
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

/// A distributed run folder: auvN.csv at the top with the formation-error column left 0
/// (the vehicles cannot know it), the errors in the channel's formation_errors.csv.
#[test]
fn figures_from_a_distributed_run_folder() {
    let run = short_run("figures-distributed", 30.0, &["--controller", "pd"]);
    let dist = run.parent().unwrap().join("distributed");
    std::fs::create_dir_all(&dist).unwrap();
    let mut errors: Vec<Vec<String>> = Vec::new();
    for id in 0..5 {
        let text = std::fs::read_to_string(run.join(format!("pd/auv{id}.csv"))).unwrap();
        let mut out = String::new();
        for (k, line) in text.lines().enumerate() {
            let (head, err) = line.rsplit_once(',').unwrap();
            if id == 1 {
                errors.push(vec![head.split(',').next().unwrap().to_string()]);
            }
            if id > 0 {
                errors[k].push(err.to_string());
            }
            out += &format!("{head},{}\n", if k == 0 { "formation_error" } else { "0" });
        }
        std::fs::write(dist.join(format!("auv{id}.csv")), out).unwrap();
    }
    errors[0] = vec!["t".into(), "auv1".into(), "auv2".into(), "auv3".into(), "auv4".into()];
    let table: String = errors.iter().map(|r| r.join(",") + "\n").collect();
    std::fs::write(dist.join("formation_errors.csv"), table).unwrap();

    let figs = Command::new(env!("CARGO_BIN_EXE_formation-figures")).arg(&dist).output().unwrap();
    assert!(figs.status.success(), "{}", String::from_utf8_lossy(&figs.stderr));
    let report = std::fs::read_to_string(dist.join("figures/report.md")).unwrap();
    // Figs 3–16 (+ the rudder detail) and the formation error; no baseline here.
    assert_eq!(report.lines().filter(|l| l.starts_with("### ")).count(), 16);
    let svg = std::fs::read_to_string(dist.join("figures/formation_error.svg")).unwrap();
    assert!(svg.contains("<polyline"), "formation_error.svg has no curves");
    // The folder does not say which controller ran: titles follow --controller.
    let titles = |dir: &str| std::fs::read_to_string(dist.join(dir).join("fig14_thrust_surge.svg")).unwrap();
    assert!(titles("figures").contains("PD law (eq. 27)"));
    let out = dist.join("figures-baseline");
    let figs = Command::new(env!("CARGO_BIN_EXE_formation-figures"))
        .arg(&dist)
        .args(["--controller", "baseline", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(figs.status.success(), "{}", String::from_utf8_lossy(&figs.stderr));
    let t = titles("figures-baseline");
    assert!(t.contains("baseline (ref. [13])") && !t.contains("PD law"));
    // The errors come from formation_errors.csv: without it the folder is refused, with
    // the file named.
    std::fs::remove_file(dist.join("formation_errors.csv")).unwrap();
    let figs = Command::new(env!("CARGO_BIN_EXE_formation-figures")).arg(&dist).output().unwrap();
    assert_eq!(figs.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&figs.stderr).contains("formation_errors.csv"));
}

#[test]
fn missing_run_folder_is_one_line_error() {
    let out = Command::new(env!("CARGO_BIN_EXE_formation-figures")).arg("/nonexistent-run").output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(stderr.lines().count(), 1);
    assert!(stderr.contains("holds no auv0.csv, pd/auv0.csv or baseline/auv0.csv"), "{stderr}");
}
