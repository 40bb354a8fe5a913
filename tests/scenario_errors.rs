//! Bad scenario input gives one clear line naming the key and the fix, never a panic.

mod common;
use common::*;

/// Loads the paper scenario with `from` replaced by `to` and returns the error line.
fn error_for(name: &str, from: &str, to: &str) -> String {
    let text = paper_text();
    assert!(text.contains(from), "test setup: `{from}` not in paper.toml");
    let err = load_text(&temp_dir(name), &text.replacen(from, to, 1)).expect_err("must be rejected");
    assert!(!err.contains('\n'), "one line: {err}");
    err
}

#[test]
fn broken_toml_names_the_line() {
    let e = error_for("syntax", "[gains]", "[gains");
    assert!(e.contains("line 16") && e.contains("invalid table header"), "{e}");
}

#[test]
fn unknown_key_is_named() {
    let e = error_for("unknown", "alpha = 0.0273", "alpha = 0.0273\nalpah = 1.0");
    assert!(e.contains("unknown field `alpah`"), "{e}");
}

#[test]
fn missing_key_is_named() {
    let e = error_for("missing", "gamma = 0.0848\n", "");
    assert!(e.contains("missing field `gamma`"), "{e}");
}

#[test]
fn nan_gain_is_rejected() {
    let e = error_for("nan", "beta = 0.8375", "beta = nan");
    assert!(e.contains("`gains.beta` is NaN"), "{e}");
}

#[test]
fn negative_duration_is_rejected() {
    let e = error_for("negdur", "duration = 1000.0", "duration = -5.0");
    assert!(e.contains("`run.duration`") && e.contains("> 0"), "{e}");
}

#[test]
fn integration_step_must_divide_the_period() {
    let e = error_for("step", "integration_step = 0.025", "integration_step = 0.03");
    assert!(e.contains("`run.integration_step`") && e.contains("whole number"), "{e}");
}

#[test]
fn unknown_follower_id_is_rejected() {
    let e = error_for("id", "id = 4", "id = 7");
    assert!(e.contains("7 is not a follower id") && e.contains("1..=4"), "{e}");
}

#[test]
fn topology_with_missing_vehicle_is_rejected() {
    let e = error_for("topo", "[[4, 3]],   # G4", "[[4, 9]],   # G4");
    assert!(e.contains("names vehicle 9"), "{e}");
}

#[test]
fn union_without_spanning_tree_is_rejected() {
    // Drop the only link into follower 3.
    let e = error_for("tree", "[[4, 3]],   # G4", "[[4, 2]],   # G4");
    assert!(e.contains("no spanning tree rooted at the leader") && e.contains("[3]"), "{e}");
}

#[test]
fn rates_rows_must_sum_to_zero() {
    let e = error_for(
        "rates",
        "rate = 0.5",
        "rates = [[-1.5, 0.5, 0.5, 0.5], [0.5, -1.5, 0.5, 0.5], [0.5, 0.5, -1.0, 0.5], [0.5, 0.5, 0.5, -1.5]]",
    );
    assert!(e.contains("row 2 sums to 0.5"), "{e}");
}

#[test]
fn unknown_controller_is_rejected() {
    let e = error_for("ctrl", "controllers = [\"pd\", \"baseline\"]", "controllers = [\"pid\"]");
    assert!(e.contains("unknown variant `pid`"), "{e}");
}

#[test]
fn inverted_initial_range_is_rejected() {
    let e = error_for("range", "north = [0.0, 60.0]", "north = [60.0, 0.0]");
    assert!(e.contains("`initial.north`"), "{e}");
}

#[test]
fn stale_vehicle_file_is_rejected() {
    let dir = temp_dir("stale");
    load_text(&dir, &paper_text()).unwrap();
    let vehicle = dir.join("vehicles/paper-auv.toml");
    let text = std::fs::read_to_string(&vehicle).unwrap().replace("fin_area = 1.5", "fin_area = 1.0");
    std::fs::write(&vehicle, text).unwrap();
    let e = formation::files::load_scenario(&dir.join("scenario.toml")).unwrap_err().to_string();
    assert!(e.contains("does not match [hull]") && e.contains("formation-sim vehicle --write"), "{e}");
}

#[test]
fn shipped_vehicle_file_is_the_paper_hull() {
    let s = paper();
    assert_eq!(s.hull, formation::scenario::paper_hull());
    let file = std::fs::read_to_string(repo().join("scenarios/vehicles/paper-auv.toml")).unwrap();
    assert_eq!(
        file,
        formation::scenario::vehicle_file_text(&s.hull),
        "regenerate with `formation-sim vehicle --write`"
    );
}

#[test]
fn cli_reports_bad_input_in_one_line_with_exit_code_2() {
    let dir = temp_dir("cli");
    load_text(&dir, &paper_text()).unwrap();
    std::fs::write(dir.join("bad.toml"), paper_text().replace("alpha = 0.0273", "alpha = -1.0")).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_formation-sim"))
        .args(["check", dir.join("bad.toml").to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(stderr.contains("`gains.alpha` is -1"), "{stderr}");
    let missing = std::process::Command::new(env!("CARGO_BIN_EXE_formation-sim"))
        .args(["check", "/nonexistent.toml"])
        .output()
        .unwrap();
    assert_eq!(missing.status.code(), Some(2));
    assert!(String::from_utf8(missing.stderr).unwrap().contains("cannot read /nonexistent.toml"));
}

#[test]
fn diverging_integration_is_reported_not_written() {
    // A 10 MN thruster makes the 0.025 s RK4 step unstable: the run must stop with a
    // named error instead of writing NaN.
    let dir = temp_dir("diverge");
    load_text(&dir, &paper_text()).unwrap();
    let vehicle = dir.join("vehicles/paper-auv.toml");
    let text = std::fs::read_to_string(&vehicle).unwrap().replace("max_thrust = 1000.0", "max_thrust = 10000000.0");
    std::fs::write(&vehicle, text).unwrap();
    let regen = std::process::Command::new(env!("CARGO_BIN_EXE_formation-sim"))
        .args(["vehicle", "--write", vehicle.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(regen.status.success());
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_formation-sim"))
        .args([
            "run",
            dir.join("scenario.toml").to_str().unwrap(),
            "--out",
            dir.join("run").to_str().unwrap(),
            "--controller",
            "pd",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert!(stderr.contains("stopped being finite") && stderr.contains("reduce run.integration_step"), "{stderr}");
    assert!(!dir.join("run/pd/auv1.csv").exists(), "no NaN time series written");
}

#[test]
fn acceleration_playout_shorter_than_the_lag_is_rejected() {
    let delay = "delay = { kind = \"abs-sine\", amplitude = 0.8, angular_rate = 1.0 }";
    let e = error_for("playout", delay, &format!("{delay}\nacceleration_playout_steps = 10"));
    assert!(e.contains("`channel.acceleration_playout_steps`") && e.contains("at least 16"), "{e}");
}
