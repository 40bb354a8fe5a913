//! Bad scenario input gives one clear line naming the key and the fix, never a panic.

use crate::common::*;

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
    assert!(e.contains("unknown control law `pid`: use one of pd, baseline, predictor"), "{e}");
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

// Exact lengths and bounds on what sizes a run (docs/model.md, "Scenario limits").

#[test]
fn offset_needs_exactly_three_values() {
    let e = error_for("offset4", "offset = [10.0, 0.0, 0.0]", "offset = [10.0, 0.0, 0.0, 5.0]");
    assert!(
        e.contains("`followers.offset`") && e.contains("follower 2 has 4 values") && e.contains("exactly 3"),
        "{e}"
    );
    let e = error_for("offset2", "offset = [10.0, 0.0, 0.0]", "offset = [10.0, 0.0]");
    assert!(e.contains("`followers.offset`") && e.contains("has 2 values"), "{e}");
}

#[test]
fn fixed_length_ranges_and_vehicle_arrays_are_exact() {
    let e = error_for("range3", "north = [0.0, 60.0]", "north = [0.0, 60.0, 90.0]");
    assert!(e.contains("`initial.north` has 3 values; give exactly 2"), "{e}");
    // The vehicle file: a sixth added mass would be dropped before the staleness check.
    let dir = temp_dir("vehicle-array");
    load_text(&dir, &paper_text()).unwrap();
    let vehicle = dir.join("vehicles/paper-auv.toml");
    let text = std::fs::read_to_string(&vehicle).unwrap().replace("4172.7608792803685]", "4172.7608792803685, 1.0]");
    std::fs::write(&vehicle, text).unwrap();
    let e = formation::files::load_scenario(&dir.join("scenario.toml")).unwrap_err().to_string();
    assert!(e.contains("`derived.added_mass` has 6 values; give exactly 5"), "{e}");
}

#[test]
fn a_run_has_at_least_one_control_step() {
    let e = error_for("tiny", "duration = 1000.0", "duration = 1e-9");
    assert!(e.contains("`run.duration`") && e.contains("at least one control period"), "{e}");
}

#[test]
fn total_steps_are_bounded() {
    // 2·10¹⁶ steps: the run would abort on its allocation or never end.
    let e = error_for("long", "duration = 1000.0", "duration = 1e15");
    assert!(e.contains("`run.duration`") && e.contains("more than the 100000000 a run may have"), "{e}");
}

#[test]
fn substeps_per_period_are_bounded() {
    let e = error_for("substeps", "integration_step = 0.025", "integration_step = 0.00000001");
    assert!(e.contains("`run.integration_step`") && e.contains("5000000 RK4 substeps"), "{e}");
}

#[test]
fn delay_longer_than_any_history_is_rejected() {
    // 1e9 s asked for a 2.7 TB packet history; 1e18 s overflowed the lag (h_d = 0).
    for amplitude in ["1e9", "1e18"] {
        let e = error_for("delay", "amplitude = 0.8", &format!("amplitude = {amplitude}"));
        assert!(e.contains("`channel.delay.amplitude`") && e.contains("steps (") && e.contains("of delay"), "{e}");
    }
    let e = error_for(
        "delay-const",
        "delay = { kind = \"abs-sine\", amplitude = 0.8, angular_rate = 1.0 }",
        "delay = { kind = \"constant\", value = 1e12 }",
    );
    assert!(e.contains("`channel.delay.value`"), "{e}");
}

#[test]
fn acceleration_playout_is_bounded() {
    let delay = "delay = { kind = \"abs-sine\", amplitude = 0.8, angular_rate = 1.0 }";
    let e = error_for("playout-big", delay, &format!("{delay}\nacceleration_playout_steps = 1000000000000000000"));
    assert!(e.contains("`channel.acceleration_playout_steps` is 1000000000000000000") && e.contains("at most"), "{e}");
}

/// The paper scenario with `n` followers on a chain 0 → 1 → … → n in one mode.
fn chain_of(n: usize) -> String {
    let text = paper_text();
    let head = &text[..text.find("[[followers]]").unwrap()];
    let tail = &text[text.find("[initial]").unwrap()..];
    let mut out = head.to_string();
    for id in 1..=n {
        out += &format!("[[followers]]\nid = {id}\noffset = [{}.0, 0.0, 0.0]\n", 10 * id);
    }
    out += "[channel]\ndelay = { kind = \"abs-sine\", amplitude = 0.8, angular_rate = 1.0 }\n[topology]\nmodes = [[";
    out += &(1..=n).map(|id| format!("[{}, {id}]", id - 1)).collect::<Vec<_>>().join(", ");
    out += "]]\nrate = 0.5\nswitching_ends = 800.0\n";
    out + tail
}

#[test]
fn follower_count_is_bounded_but_large_formations_load() {
    // Issue 11 wants formations of 64 and more: 256 followers load.
    let s = load_text(&temp_dir("followers-256"), &chain_of(256)).expect("256 followers are allowed");
    assert_eq!(s.followers(), 256);
    let e = load_text(&temp_dir("followers-2000"), &chain_of(2000)).unwrap_err();
    assert!(e.contains("`followers` has 2000 entries, more than the 1024"), "{e}");
}

#[test]
fn record_every_is_bounded_by_the_run_and_its_rows() {
    let e = error_for("every-big", "record_every = 4", "record_every = 1000000");
    assert!(e.contains("`run.record_every`") && e.contains("only step 0 would be recorded"), "{e}");
    // 1000 followers over 100 000 s recorded every step: 2·10⁹ rows.
    let text = chain_of(1000).replacen("duration = 1000.0", "duration = 100000.0", 1).replacen(
        "record_every = 4",
        "record_every = 1",
        1,
    );
    let e = load_text(&temp_dir("rows"), &text).unwrap_err();
    assert!(e.contains("`run.record_every`") && e.contains("rows") && e.contains("record every"), "{e}");
}

#[test]
fn run_work_is_bounded() {
    // 1000 followers for 10⁶ s: 2·10⁷ steps × 1001 vehicles × (2 + 1000).
    let text = chain_of(1000).replacen("duration = 1000.0", "duration = 1000000.0", 1).replacen(
        "record_every = 4",
        "record_every = 100000",
        1,
    );
    let e = load_text(&temp_dir("work"), &text).unwrap_err();
    assert!(e.contains("`run.duration`") && e.contains("units of work"), "{e}");
}

#[test]
fn duplicate_controllers_and_links_are_rejected() {
    let e = error_for("ctrl2", "controllers = [\"pd\", \"baseline\"]", "controllers = [\"pd\", \"pd\"]");
    assert!(e.contains("`run.controllers` lists \"pd\" twice"), "{e}");
    let e = error_for("link2", "[[0, 1]],   # G1", "[[0, 1], [0, 1]],   # G1");
    assert!(e.contains("`topology.modes[0]` lists link [0, 1] twice"), "{e}");
}

#[test]
fn switching_schedule_is_bounded() {
    // 1e300 s of switching at 1.5 /s would never finish sampling.
    let e = error_for("switching", "switching_ends = 800.0", "switching_ends = 1e300");
    assert!(e.contains("`topology.switching_ends`") && e.contains("switches"), "{e}");
}

#[test]
fn check_prints_a_topology_error_once() {
    let dir = temp_dir("topo-once");
    load_text(&dir, &paper_text()).unwrap();
    std::fs::write(dir.join("bad.toml"), paper_text().replace("[[4, 3]],   # G4", "[[4, 9]],   # G4")).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_formation-sim"))
        .args(["check", dir.join("bad.toml").to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert_eq!(stderr.matches("names vehicle 9").count(), 1, "printed once: {stderr}");
}

#[test]
fn shipped_scenarios_stay_valid() {
    for name in ["paper", "paper-ring", "paper-playout"] {
        formation::files::load_scenario(&repo().join(format!("scenarios/{name}.toml")))
            .unwrap_or_else(|e| panic!("{name}: {e}"));
    }
}
