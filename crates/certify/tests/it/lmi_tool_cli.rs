//! The lmi-tool CLI (issue 11, "Also wrong today"): the max-delay search never skips
//! certified delays below its first probe and says only what it tested; every numeric
//! flag is bounded and takes a negative value to its one-line validation; exact-margin
//! says why there is no margin instead of printing NaN.

use std::process::{Command, Output};

fn lmi_tool(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_lmi-tool")).args(args).output().unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Exit code 2, nothing on stdout, one stderr line `error: …` containing `needle`.
fn assert_bad_input(args: &[&str], needle: &str) {
    let out = lmi_tool(args);
    let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
    assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}{stdout}");
    assert_eq!(stderr.lines().count(), 1, "{args:?}: {stderr}");
    assert!(stderr.starts_with("error: ") && stderr.contains(needle), "{args:?}: {stderr}");
    assert!(stdout.is_empty(), "{args:?}: {stdout}");
}

fn json(out: &Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}: {}{}", text(&out.stdout), text(&out.stderr)))
}

#[test]
fn max_delay_finds_certified_delays_below_a_failing_first_probe() {
    // --resolution 1 raises the first probe to h_d = 1 s, which fails (the boundary of the
    // paper set is ≈ 0.98 s): the search used to stop there, "not certified even for 1 s".
    let out = lmi_tool(&["max-delay", "--resolution", "1", "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let m = &json(&out)["max_delay"];
    let h = m["h_d"].as_f64().expect("a certified h_d");
    let fail = m["first_failure"].as_f64().expect("a failure above it");
    assert!(h > 0.0 && h < fail && fail - h <= 1.0, "{m}");
    // And the certified point is one: certify it on its own.
    let out = lmi_tool(&["certify", "--h-d", &h.to_string()]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stdout));
}

#[test]
fn max_delay_without_a_certified_delay_says_how_far_down_it_tried() {
    // α = 0: no delay is certified. The search halves below the resolution and reports
    // the smallest h_d it tried, at most the resolution.
    let out = lmi_tool(&["max-delay", "--alpha", "0", "--resolution", "0.2"]);
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{stdout}{}", text(&out.stderr));
    assert!(stdout.contains("not certified for any h_d tried, down to 0.2000 s"), "{stdout}");
    let out = lmi_tool(&["max-delay", "--alpha", "0", "--resolution", "0.2", "--json"]);
    let m = &json(&out)["max_delay"];
    assert!(m["h_d"].is_null() && m["first_failure"].as_f64().unwrap() <= 0.2, "{m}");
}

#[test]
fn grid_of_the_region_map_is_bounded() {
    // --grid 0 used to exit 0 with an empty map, --grid 100000 to grow to 24 GB.
    let csv = std::env::temp_dir().join(format!("lmi-tool-cli-{}.csv", std::process::id()));
    let csv = csv.to_str().unwrap();
    for g in ["0", "1", "-1", "102", "100000"] {
        assert_bad_input(&["ranges", "--grid", g, "--region-csv", csv], "--grid");
    }
    assert!(!std::path::Path::new(csv).exists(), "no map written");
}

#[test]
fn other_numeric_flags_are_bounded() {
    for (args, flag) in [
        (&["certify", "--kkt-threads", "100000"][..], "--kkt-threads"),
        (&["certify", "--tol", "1e-300"], "--tol"),
        (&["certify", "--h-d", "1e300"], "--h-d"),
        (&["max-delay", "--h-max", "1e9"], "--h-max"),
        (&["max-delay", "--resolution", "1e-9"], "--resolution"),
        (&["ranges", "--rel-tol", "0"], "--rel-tol"),
        (&["ranges", "--region-csv", "x.csv", "--alpha-axis", "0,inf"], "--alpha-axis"),
    ] {
        assert_bad_input(args, flag);
    }
}

#[test]
fn negative_numbers_reach_the_one_line_validation() {
    // `--alpha -0.1` used to be clap's "unexpected argument" with a usage dump.
    for (args, needle) in [
        (&["certify", "--alpha", "-0.1"][..], "alpha"),
        (&["certify", "--beta", "-0.1"], "beta"),
        (&["certify", "--gamma", "-0.1"], "gamma"),
        (&["certify", "--h-d", "-0.1"], "--h-d"),
        (&["certify", "--r", "-0.1"], "r = -0.1"),
        (&["certify", "--rate", "-0.1"], "--rate"),
        (&["certify", "--tol", "-0.1"], "--tol"),
        (&["certify", "--kkt-threads", "-1"], "--kkt-threads"),
        (&["max-delay", "--resolution", "-0.1"], "--resolution"),
        (&["max-delay", "--h-max", "-0.1"], "--h-max"),
        (&["ranges", "--rel-tol", "-0.1"], "--rel-tol"),
        (&["ranges", "--grid", "-1"], "--grid"),
        (&["ranges", "--region-csv", "x.csv", "--beta-axis", "-1,2"], "--beta-axis"),
        (&["exact-margin", "--alpha", "-0.1"], "alpha"),
    ] {
        assert_bad_input(args, needle);
        assert!(!text(&lmi_tool(args).stderr).contains("Usage"));
    }
}

#[test]
fn exact_margin_says_why_there_is_no_margin() {
    // α = 0: not Hurwitz at τ = 0; γ = 2: ρ(γL1) = 2 ≥ 1. Both used to print ω = NaN.
    for (args, why) in [
        (&["exact-margin", "--alpha", "0"][..], "unstable at τ = 0"),
        (&["exact-margin", "--gamma", "2"], "ρ(γL1) = 2.0000 ≥ 1"),
    ] {
        let out = lmi_tool(args);
        let stdout = text(&out.stdout);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stdout}");
        assert!(stdout.contains(why) && !stdout.contains("NaN"), "{args:?}: {stdout}");
    }
    let out = lmi_tool(&["exact-margin"]);
    let stdout = text(&out.stdout);
    assert!(stdout.contains("exact delay margin τ* = ") && !stdout.contains("NaN"), "{stdout}");
}

#[test]
fn the_predictor_gets_its_own_check_with_a_scenario_and_a_one_line_refusal_of_the_lmi() {
    // Issue 21: the predictor's loop is not eq. (28)'s. With a scenario, lmi-tool prints
    // its exact check per phase (docs/predictor-law.md §3); every LMI path refuses it in
    // one line rather than certifying another system.
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/");
    let paper = format!("{root}paper.toml");
    let out = lmi_tool(&["certify", "--scenario", &paper, "--law", "predictor", "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}{}", text(&out.stdout), text(&out.stderr));
    let v = json(&out);
    let phases: Vec<_> = v["predictor"].as_array().unwrap().iter().map(|p| p["phase"].clone()).collect();
    assert_eq!(phases, [serde_json::json!("switching"), serde_json::json!("union")], "{v}");
    assert_eq!(v["certified"], serde_json::json!(true), "{v}");
    // A cycle among followers: refused, exit 1, the reason named.
    let ring = format!("{root}paper-ring.toml");
    let out = lmi_tool(&["certify", "--scenario", &ring, "--law", "predictor"]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out.stderr));
    assert!(
        text(&out.stdout).contains("NOT CERTIFIED (followers [1, 2, 3, 4] hear each other in a cycle"),
        "{}",
        text(&out.stdout)
    );
    // ALOHA with losses: neither the LMI nor the sampled verdict covers it; never "stable".
    let aloha = format!("{root}paper-aloha-modem.toml");
    let out = lmi_tool(&["certify", "--scenario", &aloha, "--law", "predictor"]);
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    assert!(
        stdout.contains("law predictor: the sampled verdict (§18) has no per-cycle form")
            && !stdout.contains("MEAN-SQUARE STABLE ("),
        "{stdout}"
    );
    // The LMI paths: one line naming the law and its own check.
    for args in [
        &["certify", "--law", "predictor"][..],
        &["certify", "--scenario", &paper, "--law", "predictor", "--variant", "markov"],
        &["max-delay", "--law", "predictor"],
        &["exact-margin", "--law", "predictor"],
    ] {
        assert_bad_input(args, "the predictor law's closed loop is not eq. (28)'s");
    }
}
