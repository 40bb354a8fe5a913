//! `formation-sim campaign` and `campaign-merge` (docs/campaigns.md): a stopped campaign
//! resumes to the same result file as an uninterrupted one, shards merged equal one
//! unsharded run, the certificate is per parameter point, divergence stops a run early,
//! and bad input is one line.

use crate::common::*;
use std::path::{Path, PathBuf};
use std::process::Command;

fn sim(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_formation-sim")).args(args).output().expect("formation-sim runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A campaign of 12 short runs (30 s each: the machinery, not convergence, is tested):
/// 3 seeds × α ∈ {paper, 0.5} × β ∈ {paper, 2.0}.
fn campaign_file(dir: &Path, extra: &str) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let path = dir.join("c.toml");
    let text = format!(
        r#"name = "test"
scenario = "{}"
[set]
"run.duration" = 30.0
"metrics.steady_state_window" = 10.0
[vary]
"run.seed" = {{ range = [1, 3] }}
"gains.alpha" = [0.0273, 0.5]
"gains.beta" = [0.8375, 2.0]
{extra}"#,
        repo().join("scenarios/paper.toml").display()
    );
    std::fs::write(&path, text).unwrap();
    path
}

fn run_campaign(file: &Path, out: &Path, extra: &[&str]) -> (i32, String, String) {
    let mut args = vec!["campaign", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--threads", "2"];
    args.extend_from_slice(extra);
    sim(&args)
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn resumed_and_sharded_campaigns_equal_an_uninterrupted_one() {
    let dir = temp_dir("campaign-resume");
    let file = campaign_file(&dir, "");
    // Uninterrupted.
    let whole = dir.join("whole");
    let (code, stdout, stderr) = run_campaign(&file, &whole, &[]);
    assert!(code == 0 || code == 3, "{stderr}");
    let reference = read(&whole.join("results.csv"));
    let lines: Vec<&str> = reference.lines().collect();
    assert_eq!(lines.len(), 2 + 12, "{reference}");
    assert!(lines[0].starts_with("# campaign: test; runs 12; id "), "{}", lines[0]);
    assert_eq!(
        lines[1],
        "run,gains.alpha,gains.beta,run.seed,certified,outcome,convergence_time_s,steady_state_error_m,final_error_m,max_error_m,diverged_at_s,refusal"
    );
    for (k, line) in lines[2..].iter().enumerate() {
        assert!(line.starts_with(&format!("{k},")), "rows sorted by run: {line}");
    }
    // The certificate is per parameter point: equal for the three seeds of a point, and
    // the paper's gains are certified.
    let certified: Vec<&str> = lines[2..].iter().map(|l| l.split(',').nth(4).unwrap()).collect();
    assert_eq!(certified[0..3], ["true"; 3]);
    for point in certified.chunks(3) {
        assert!(point.iter().all(|c| *c == point[0]), "{certified:?}");
    }
    // The refusal column is the verdict's kind (certify::Reason::kind), empty exactly
    // for certified rows.
    for line in &lines[2..] {
        let cols: Vec<&str> = line.split(',').collect();
        let (certified, refusal) = (cols[4], cols[11]);
        match certified {
            "true" => assert_eq!(refusal, "", "{line}"),
            _ => assert!(["infeasible", "solver_status", "check_failed"].contains(&refusal), "{line}"),
        }
    }
    assert!(stdout.contains("| certified |"), "{stdout}");
    // Stopped after 5 runs, then resumed: byte for byte the same file.
    let resumed = dir.join("resumed");
    let (code, _, stderr) = run_campaign(&file, &resumed, &["--max-runs", "5"]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stderr.contains("campaign: 5 new runs") && stderr.contains("5 of 12 runs"), "{stderr}");
    assert_eq!(read(&resumed.join("results.csv")).lines().count(), 2 + 5);
    // A kill while writing leaves a torn last line: it is dropped and that run redone.
    let mut partial = read(&resumed.join("results.csv"));
    partial.push_str("5,0.5,0.83");
    std::fs::write(resumed.join("results.csv"), partial).unwrap();
    let (code, _, stderr) = run_campaign(&file, &resumed, &[]);
    assert!(code == 0 || code == 3, "{stderr}");
    assert_eq!(read(&resumed.join("results.csv")), reference);
    // Nothing is run twice: a finished campaign run again changes nothing.
    let (_, _, stderr) = run_campaign(&file, &resumed, &[]);
    assert!(stderr.contains("campaign: 0 new runs"), "{stderr}");
    assert_eq!(read(&resumed.join("results.csv")), reference);
    // Three shards, merged: the same file.
    let shards = dir.join("shards");
    for i in 0..3 {
        let (code, _, stderr) = run_campaign(&file, &shards, &["--shard", &format!("{i}/3")]);
        assert!(code == 0 || code == 3, "{stderr}");
    }
    let parts: Vec<String> =
        (0..3).map(|i| shards.join(format!("results-{i}-of-3.csv")).display().to_string()).collect();
    let merged = dir.join("merged.csv");
    let mut args = vec!["campaign-merge"];
    args.extend(parts.iter().map(String::as_str));
    args.extend(["--out", merged.to_str().unwrap()]);
    let (code, _, stderr) = sim(&args);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(read(&merged), reference);
    // A missing shard is refused, naming what is missing.
    let (code, _, stderr) = sim(&["campaign-merge", &parts[0], &parts[1], "--out", merged.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(stderr.contains("4 of 12 runs are missing") && stderr.lines().count() == 1, "{stderr}");
    // A result file of another campaign is refused, for resume and for merge.
    let other = campaign_file(&dir.join("other"), "\"gains.gamma\" = [0.0, 0.0848]\n");
    let (code, _, stderr) = run_campaign(&other, &whole, &[]);
    assert_eq!(code, 2);
    assert!(stderr.contains("another campaign"), "{stderr}");
    let (_, _, _) = run_campaign(&other, &dir.join("other-out"), &["--max-runs", "1"]);
    let foreign = dir.join("other-out/results.csv").display().to_string();
    let (code, _, stderr) = sim(&["campaign-merge", &parts[0], &foreign, "--out", merged.to_str().unwrap()]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("another campaign"), "{stderr}");
}

#[test]
fn divergence_stops_a_run_early_and_is_its_outcome() {
    let dir = temp_dir("campaign-diverge");
    // A threshold below the initial distance to the slots: every run diverges at once.
    let file = campaign_file(&dir, "[outcome]\ndiverged_error = 1.0\n");
    let (code, _, stderr) = run_campaign(&file, &dir.join("out"), &[]);
    assert_eq!(code, 3, "certified runs that diverge are flagged: {stderr}");
    let text = read(&dir.join("out/results.csv"));
    for line in text.lines().skip(2) {
        let cols: Vec<&str> = line.split(',').collect();
        assert_eq!(cols[5], "diverged", "{line}");
        assert_eq!(cols[10], "0", "stopped at the first step: {line}");
        assert_eq!((cols[7], cols[8]), ("", ""), "no steady state of a stopped run: {line}");
    }
}

#[test]
fn bad_campaigns_are_one_line_errors() {
    let dir = temp_dir("campaign-bad");
    let cases = [
        ("\"gains.alpha\" = []", "vary.gains.alpha"),
        ("\"gains.zeta\" = [1.0]", "gains.zeta"),
        ("\"run.duration\" = [-5.0]", "run.duration"),
    ];
    for (vary, key) in cases {
        let path = dir.join("bad.toml");
        let text = format!(
            "name = \"bad\"\nscenario = \"{}\"\n[vary]\n{vary}\n",
            repo().join("scenarios/paper.toml").display()
        );
        std::fs::write(&path, text).unwrap();
        let (code, _, stderr) = run_campaign(&path, &dir.join("out"), &[]);
        assert_eq!(code, 2, "{vary}: {stderr}");
        assert!(stderr.starts_with("error: ") && stderr.trim_end().lines().count() == 1, "{vary}: {stderr}");
        assert!(stderr.contains(key), "{vary}: {stderr}");
    }
    let (code, _, stderr) = run_campaign(&campaign_file(&dir, ""), &dir.join("o"), &["--shard", "3/3"]);
    assert_eq!(code, 2);
    assert!(stderr.contains("--shard"), "{stderr}");
    let (code, _, stderr) = sim(&["campaign", "/nonexistent/c.toml"]);
    assert_eq!(code, 2);
    assert!(stderr.contains("/nonexistent/c.toml") && stderr.trim_end().lines().count() == 1, "{stderr}");
}

/// A campaign killed with SIGKILL mid-run (not a polite stop) resumes to the file of an
/// uninterrupted one.
#[cfg(unix)]
#[test]
fn a_killed_campaign_resumes_to_the_uninterrupted_file() {
    let dir = temp_dir("campaign-kill");
    // 20 runs of the paper scenario (1000 s; they converge): long enough that the kill
    // lands in the middle.
    let file = dir.join("k.toml");
    let text = format!(
        "name = \"kill\"\nscenario = \"{}\"\n[vary]\n\"run.seed\" = {{ range = [1, 20] }}\n",
        repo().join("scenarios/paper.toml").display()
    );
    std::fs::write(&file, text).unwrap();
    let whole = dir.join("whole");
    let (code, _, stderr) = run_campaign(&file, &whole, &[]);
    assert_eq!(code, 0, "{stderr}");
    let reference = read(&whole.join("results.csv"));
    let killed = dir.join("killed");
    let mut child = Command::new(env!("CARGO_BIN_EXE_formation-sim"))
        .args(["campaign", file.to_str().unwrap(), "--out", killed.to_str().unwrap(), "--threads", "2"])
        .stderr(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let results = killed.join("results.csv");
    let start = std::time::Instant::now();
    while start.elapsed() < std::time::Duration::from_secs(60) {
        if std::fs::read_to_string(&results).map_or(0, |t| t.lines().count()) >= 2 + 5 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let partial = read(&results).lines().count() - 2;
    println!("killed after {partial} of 20 runs");
    let (code, _, stderr) = run_campaign(&file, &killed, &[]);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(read(&results), reference);
}
