//! `formation-figures campaign`: the figures and the agreement table of a campaign's
//! result CSV (the contract of `formation-sim campaign`), and its refusal of bad files.

use crate::common::temp_dir;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const METRICS: &str =
    "certified,outcome,convergence_time_s,steady_state_error_m,final_error_m,max_error_m,diverged_at_s,refusal";

/// One synthetic run: its varied values and what the campaign would have recorded.
struct Row {
    values: Vec<f64>,
    certified: bool,
    outcome: &'static str,
}

/// The cells after `certified,outcome` for an outcome, as the campaign writes them.
fn metrics(outcome: &str, k: usize) -> String {
    let k = k as f64;
    match outcome {
        "converged" => format!("{},{},{},{},", 800.0 + 10.0 * k, 0.05 + 0.01 * k, 0.04, 30.0 + k),
        "bounded" => format!(",{},{},{},", 0.6 + 0.1 * k, 0.7, 40.0),
        "diverged" => format!(",,,{},{}", 1000.0 + k, 150.0 + k),
        _ => unreachable!(),
    }
}

fn csv(name: &str, keys: &[&str], rows: &[Row]) -> String {
    // The first line as formation-sim writes it.
    let mut text = format!("# campaign: {name}; runs {}; id 00c0ffee00c0ffee\nrun,", rows.len());
    for key in keys {
        text += key;
        text += ",";
    }
    text += METRICS;
    text += "\n";
    for (id, row) in rows.iter().enumerate() {
        let values: String = row.values.iter().map(|v| format!("{v},")).collect();
        // Not certified: the verdict's kind (certify::Reason::kind) in the last column.
        let refusal = if row.certified { "" } else { "infeasible" };
        text += &format!("{id},{values}{},{},{},{refusal}\n", row.certified, row.outcome, metrics(row.outcome, id));
    }
    text
}

/// A 3 × 3 (α, β) grid × 2 seeds: the certificate accepts the four points with α ≤ 0.2
/// and β ≤ 1.0; outcomes are mixed, including a certified seed that stays bounded.
fn grid_rows() -> Vec<Row> {
    let outcome = |alpha: f64, beta: f64, seed: u32| -> &'static str {
        match ((alpha * 10.0).round() as u32, (beta * 10.0).round() as u32, seed) {
            (2, 10, 2) => "bounded",
            (3, 10, 2) => "bounded",
            (1, 15, _) => "bounded",
            (2, 15, 1) => "bounded",
            (2, 15, 2) | (3, 15, _) => "diverged",
            _ => "converged",
        }
    };
    let mut rows = Vec::new();
    for alpha in [0.1, 0.2, 0.3] {
        for beta in [0.5, 1.0, 1.5] {
            for seed in [1, 2] {
                rows.push(Row {
                    values: vec![seed as f64, alpha, beta],
                    certified: alpha <= 0.2 && beta <= 1.0,
                    outcome: outcome(alpha, beta, seed),
                });
            }
        }
    }
    rows
}

fn figures(args: &[&Path]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_formation-figures")).arg("campaign").args(args).output().unwrap()
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// Width and height from a PNG's IHDR chunk, after checking the signature.
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{} is not a PNG", path.display());
    assert_eq!(&bytes[12..16], b"IHDR", "{}", path.display());
    assert!(bytes.len() > 20_000, "{} is only {} bytes: an empty picture?", path.display(), bytes.len());
    let be = |i: usize| u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap());
    (be(16), be(20))
}

/// The count in the agreement table's row `| certificate | outcome | n |`.
fn table_count(stdout: &str, certificate: &str, outcome: &str) -> usize {
    let prefix = format!("| {certificate} | {outcome} | ");
    let line = stdout.lines().find(|l| l.starts_with(&prefix)).unwrap_or_else(|| panic!("no row {prefix}in\n{stdout}"));
    line[prefix.len()..].trim_end_matches(" |").parse().unwrap()
}

#[test]
fn grid_campaign_draws_three_figures_and_counts_agreement() {
    let dir = temp_dir("campaign-figures-grid");
    let rows = grid_rows();
    let results = write(&dir, "results.csv", &csv("grid", &["run.seed", "gains.alpha", "gains.beta"], &rows));
    let out = figures(&[&results]);
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));

    // The default folder is figures/ beside the CSV.
    let figs = dir.join("figures");
    for name in ["campaign_convergence", "campaign_errors", "campaign_region"] {
        let (w, h) = png_size(&figs.join(format!("{name}.png")));
        assert!(w >= 800 && h >= 600, "{name}.png is {w} × {h}");
        let svg = std::fs::read_to_string(figs.join(format!("{name}.svg"))).unwrap();
        assert!(svg.starts_with("<svg"), "{name}.svg");
    }
    let report = std::fs::read_to_string(figs.join("report.md")).unwrap();
    assert!(report.contains("![campaign_region](campaign_region.png)"), "{report}");

    // The table counts runs, checked against the synthetic data.
    let count = |certified: bool, pred: &dyn Fn(&str) -> bool| {
        rows.iter().filter(|r| r.certified == certified && pred(r.outcome)).count()
    };
    let expect = [
        ("certified", "converged", count(true, &|o| o == "converged")),
        ("certified", "not converged", count(true, &|o| o != "converged")),
        ("not certified", "converged", count(false, &|o| o == "converged")),
        ("not certified", "bounded", count(false, &|o| o == "bounded")),
        ("not certified", "diverged", count(false, &|o| o == "diverged")),
    ];
    for (certificate, outcome, n) in expect {
        assert!(n > 0, "the synthetic data covers {certificate} & {outcome}");
        assert_eq!(table_count(&stdout, certificate, outcome), n, "{certificate} & {outcome}\n{stdout}");
    }
    // Run 9 (α 0.2, β 1.0, seed 2) is certified but only bounded: named as a soundness bug.
    assert!(stdout.contains("Runs: 9\n") && stdout.contains("soundness bug"), "{stdout}");
    assert!(stdout.contains("## Agreement: campaign grid (18 runs)"), "{stdout}");
}

/// The region map draws every grid point once, by its worst outcome over the seeds,
/// filled when certified: read back from the SVG's markers (colours of campaign_plots.rs).
#[test]
fn region_map_marks_the_worst_outcome_of_each_point() {
    let dir = temp_dir("campaign-figures-region");
    let results = write(&dir, "results.csv", &csv("grid", &["run.seed", "gains.alpha", "gains.beta"], &grid_rows()));
    let out_dir = dir.join("elsewhere");
    let out = figures(&[&results, Path::new("--out"), &out_dir]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let svg = std::fs::read_to_string(out_dir.join("campaign_region.svg")).unwrap();
    let green_circles = |filled: bool| {
        svg.lines()
            .filter(|l| l.contains("<circle"))
            .filter(|l| if filled { l.contains("fill=\"#2CA02C\"") } else { l.contains("stroke=\"#2CA02C\"") })
            .count()
    };
    // Converged on both seeds: three certified points (+ the legend's marker), one not.
    assert_eq!(green_circles(true), 3 + 1, "{svg}");
    assert_eq!(green_circles(false), 1, "{svg}");
    assert!(!dir.join("figures").exists(), "--out is honoured");

    // The error figure: one dot per (α, β) point at its worst seed, coloured by the worst
    // outcome (4 points converged on both seeds, 3 bounded on one; + a legend marker each).
    let svg = std::fs::read_to_string(out_dir.join("campaign_errors.svg")).unwrap();
    let dots = |colour: &str| svg.lines().filter(|l| l.contains("<circle") && l.contains(colour)).count();
    assert_eq!(dots("fill=\"#2CA02C\""), 4 + 1, "{svg}");
    assert_eq!(dots("fill=\"#FF7F0E\""), 3 + 1, "{svg}");
}

/// Only seeds vary: one parameter point, so the error figure shows the distribution
/// over seeds, and there is no region map (said on stderr).
#[test]
fn seed_only_campaign_skips_the_region_map() {
    let dir = temp_dir("campaign-figures-seeds");
    let rows: Vec<Row> = (1..=12)
        .map(|seed| Row {
            values: vec![seed as f64],
            certified: true,
            outcome: if seed % 5 == 0 { "bounded" } else { "converged" },
        })
        .collect();
    let results = write(&dir, "seeds.csv", &csv("paper seeds", &["run.seed"], &rows));
    let out = figures(&[&results]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("no campaign_region figure") && stderr.contains("gains.alpha"), "{stderr}");
    let figs = dir.join("figures");
    png_size(&figs.join("campaign_convergence.png"));
    png_size(&figs.join("campaign_errors.png"));
    assert!(!figs.join("campaign_region.png").exists());
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert_eq!(table_count(&stdout, "certified", "converged"), 10, "{stdout}");
    assert_eq!(table_count(&stdout, "certified", "not converged"), 2, "{stdout}");
}

/// Runs `campaign` on `text` and returns its one-line error (exit 2).
fn refused(name: &str, text: &str) -> (PathBuf, String) {
    let dir = temp_dir(&format!("campaign-figures-bad-{name}"));
    let path = write(&dir, "results.csv", text);
    let out = figures(&[&path]);
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(out.status.code(), Some(2), "{name}: {stderr}");
    assert_eq!(stderr.lines().count(), 1, "{name}: one line\n{stderr}");
    assert!(stderr.starts_with("error: ") && stderr.contains(&path.display().to_string()), "{name}: {stderr}");
    assert!(!dir.join("figures").exists(), "{name}: nothing drawn from a bad file");
    (path, stderr)
}

fn good_text() -> String {
    csv("grid", &["run.seed", "gains.alpha", "gains.beta"], &grid_rows())
}

#[test]
fn missing_results_file_is_one_line_error() {
    let path = std::env::temp_dir().join("auv-formation-no-such-results.csv");
    let out = figures(&[&path]);
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(stderr.contains("cannot read") && stderr.contains(&path.display().to_string()), "{stderr}");
}

#[test]
fn wrong_header_names_its_column() {
    let text = good_text().replace("steady_state_error_m", "steady_error");
    let (_, e) = refused("header", &text);
    assert!(
        e.contains("line 2, column 8") && e.contains("`steady_error`") && e.contains("steady_state_error_m"),
        "{e}"
    );
    let (_, e) = refused("no-comment", &text.lines().skip(1).collect::<Vec<_>>().join("\n"));
    assert!(e.contains("line 1, column 1") && e.contains("# campaign:"), "{e}");
}

#[test]
fn unknown_outcome_names_line_and_column() {
    // Line 5 holds run 2.
    let text = good_text().replacen("\n2,1,0.1,1,true,converged,", "\n2,1,0.1,1,true,exploded,", 1);
    assert_ne!(text, good_text(), "the edit applies");
    let (_, e) = refused("outcome", &text);
    assert!(e.contains("line 5, column 6 (`outcome`)") && e.contains("`exploded`"), "{e}");
}

#[test]
fn non_number_names_line_and_column() {
    let text = good_text().replacen("\n1,2,0.1,0.5,", "\n1,2,zero.1,0.5,", 1);
    assert_ne!(text, good_text(), "the edit applies");
    let (_, e) = refused("number", &text);
    assert!(e.contains("line 4, column 3 (`gains.alpha`)") && e.contains("`zero.1` is not a number"), "{e}");
    let text = good_text().replacen("\n1,2,0.1,0.5,true,converged,810,", "\n1,2,0.1,0.5,true,converged,NaN,", 1);
    assert_ne!(text, good_text(), "the edit applies");
    let (_, e) = refused("nan", &text);
    assert!(e.contains("line 4, column 7 (`convergence_time_s`)"), "{e}");
    let text =
        good_text().replacen("\n1,2,0.1,0.5,true,converged,810,0.06", "\n1,2,0.1,0.5,true,converged,810,O.06", 1);
    assert_ne!(text, good_text(), "the edit applies");
    let (_, e) = refused("metric", &text);
    assert!(e.contains("line 4, column 8 (`steady_state_error_m`): `O.06") && e.contains("is not a number"), "{e}");
}

#[test]
fn a_refusal_goes_with_not_certified_only() {
    // Line 3 holds run 0 (certified), line 4 run 1.
    let text = good_text().replacen(
        "\n0,1,0.1,0.5,true,converged,800,0.05,0.04,30,,\n",
        "\n0,1,0.1,0.5,true,converged,800,0.05,0.04,30,,infeasible\n",
        1,
    );
    assert_ne!(text, good_text(), "the edit applies");
    let (_, e) = refused("certified-refusal", &text);
    assert!(e.contains("line 3, column 12 (`refusal`): a certified run with a refusal `infeasible`"), "{e}");
    let not_certified = good_text();
    let line = not_certified.lines().position(|l| l.contains(",false,")).expect("a run not certified");
    let text: String = not_certified
        .lines()
        .enumerate()
        .map(|(i, l)| if i == line { l.trim_end_matches("infeasible").to_string() } else { l.to_string() } + "\n")
        .collect();
    let (_, e) = refused("missing-refusal", &text);
    assert!(
        e.contains(&format!("line {}, column 12 (`refusal`): a run not certified without its refusal kind", line + 1)),
        "{e}"
    );
}

#[test]
fn truncated_and_repeated_rows_are_refused() {
    let good = good_text();
    let cut = good.trim_end().rsplit_once(',').unwrap().0.to_string() + "\n";
    let (_, e) = refused("truncated", &cut);
    assert!(e.contains("line 20, column 12 (`refusal`): missing"), "{e}");
    let repeated = good.replacen("\n1,2,", "\n0,2,", 1);
    let (_, e) = refused("repeated", &repeated);
    assert!(e.contains("line 4, column 1 (`run`): run 0 again (first on line 3)"), "{e}");
}

/// A running campaign's file: rows in the order runs finished, the last line cut off
/// by a kill (no newline). The figures are drawn from the complete rows, in run order.
#[test]
fn unsorted_rows_and_a_torn_last_line_are_read() {
    let dir = temp_dir("campaign-figures-running");
    let good = good_text();
    let mut lines: Vec<&str> = good.lines().collect();
    lines[2..].reverse();
    let shuffled = lines.join("\n") + "\n";
    let sorted = figures(&[&write(&dir, "sorted.csv", &good), Path::new("--out"), &dir.join("a")]);
    let unsorted = figures(&[&write(&dir, "unsorted.csv", &shuffled), Path::new("--out"), &dir.join("b")]);
    assert!(unsorted.status.success(), "{}", String::from_utf8_lossy(&unsorted.stderr));
    assert_eq!(String::from_utf8(unsorted.stdout).unwrap(), String::from_utf8(sorted.stdout).unwrap());

    // Cut within the last row (run 17, diverged, not certified).
    let torn = &good[..good.trim_end().len() - 3];
    let out = figures(&[&write(&dir, "torn.csv", torn), Path::new("--out"), &dir.join("c")]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("line 20 is cut off"), "{stderr}");
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert!(stdout.contains("(17 runs)"), "{stdout}");
    let diverged = grid_rows().iter().filter(|r| !r.certified && r.outcome == "diverged").count();
    assert_eq!(table_count(&stdout, "not certified", "diverged"), diverged - 1, "{stdout}");
}

/// A varied key whose values are not numbers (a topology set by name) groups the runs
/// by name; the error figure then has one dot per name.
#[test]
fn text_values_of_a_varied_key_are_points_too() {
    let dir = temp_dir("campaign-figures-text");
    let mut text = String::from("# campaign: sets; runs 6; id 1\nrun,run.seed,topology.set,");
    text += METRICS;
    text += "\n";
    for (id, (set, seed)) in ["ring", "tdma", "ring", "tdma", "ring", "tdma"].iter().zip([1, 1, 2, 2, 3, 3]).enumerate()
    {
        text += &format!("{id},{seed},{set},true,converged,{},0.1,0.1,30,,\n", 700 + id);
    }
    let results = write(&dir, "results.csv", &text);
    let out = figures(&[&results]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let svg = std::fs::read_to_string(dir.join("figures/campaign_errors.svg")).unwrap();
    // Two points (ring, tdma) + the legend's marker.
    assert_eq!(svg.lines().filter(|l| l.contains("<circle") && l.contains("fill=\"#2CA02C\"")).count(), 2 + 1);
    let texts: Vec<&str> = svg.lines().map(str::trim).collect();
    assert!(texts.contains(&"ring") && texts.contains(&"tdma"), "the points are labelled by name");
}
