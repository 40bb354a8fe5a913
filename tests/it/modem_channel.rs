//! The modem channel (`[channel] model = "modem"`, docs/model.md) end to end in one
//! process: the shipped TDMA and ALOHA scenarios run, their link statistics add up, the
//! TDMA formation's steady error is the forced response a second method predicts, runs
//! are reproducible, and every bad `[channel.modem]` value is one `error:` line naming
//! its key. (The physics checks of the channel itself — d/c + frame time, ALOHA
//! throughput, Gilbert–Elliott, TDMA discipline, Thorp — are unit tests of
//! `formation::modem`.)

use crate::common::*;
use formation::control::ControlLaw;
use formation::sim::run;

fn shipped_text(name: &str) -> String {
    std::fs::read_to_string(repo().join(format!("scenarios/{name}.toml"))).unwrap()
}

fn shipped(name: &str) -> formation::scenario::Scenario {
    formation::files::load_scenario(&repo().join(format!("scenarios/{name}.toml"))).unwrap()
}

fn edited(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "test setup: `{from}` not in the text");
    text.replacen(from, to, 1)
}

fn error_of(name: &str, text: &str) -> String {
    let e = load_text(&temp_dir(name), text).expect_err("must be rejected");
    assert!(!e.contains('\n'), "one line: {e}");
    e
}

#[test]
fn tdma_delivers_every_frame_and_its_steady_error_is_the_forced_response() {
    let s = shipped("paper-tdma-modem");
    let out = run(&s, ControlLaw::Pd, |_, _| {});
    assert!(out.diverged.is_none());
    let stats = out.link_stats.as_ref().expect("modem statistics");
    // 1000 s = 50 cycles; the last one ends at t = 1000 s, after the run: 49 resolved.
    for l in stats {
        assert_eq!((l.sent, l.delivered), (49, 49), "{l:?}");
    }
    assert_eq!(out.frames.len(), 49 * 4);
    // A second method for the steady error: linearized, follower 1 (one hop from the
    // leader) obeys ë = −α e(t−τ) − β ė(t−τ) − a₀(t), a₀ the leader's centripetal
    // acceleration on the helix (v²/R, turning at ω₀). With τ at its mean 30 s, the
    // forced amplitude is |a₀| / |−ω₀² + (α + iβω₀) e^(−iω₀τ)|.
    let (alpha, beta) = (s.gains.alpha, s.gains.beta);
    let path = &s.leader.path;
    let w0 = path.angular_rate;
    let a0 = path.radius * w0 * w0;
    let (re, im) = (alpha, beta * w0);
    let phase = -w0 * 30.0;
    let (dr, di) = (re * phase.cos() - im * phase.sin() - w0 * w0, re * phase.sin() + im * phase.cos());
    let predicted = a0 / (dr * dr + di * di).sqrt();
    for follower in [1, 4] {
        let steady = out.metrics.followers[follower - 1].steady_state_error;
        assert!(
            (steady / predicted - 1.0).abs() < 0.1,
            "follower {follower}: steady error {steady} m vs the forced response {predicted} m"
        );
    }
    // The certificate is about the error dynamics, not this forced part: with the
    // leader turning, the 0.5 m convergence band is never reached (docs/modem-study.md).
    assert!(predicted > 10.0);
}

#[test]
fn aloha_loses_frames_by_cause_and_runs_are_reproducible() {
    let s = shipped("paper-aloha-modem");
    let a = run(&s, ControlLaw::Pd, |_, _| {});
    let b = run(&s, ControlLaw::Pd, |_, _| {});
    assert_eq!(a.link_stats, b.link_stats);
    assert_eq!(a.frames, b.frames);
    assert_eq!(a.records, b.records);
    let stats = a.link_stats.unwrap();
    let total = |f: fn(&formation::modem::LinkStats) -> u64| stats.iter().map(f).sum::<u64>();
    assert!(total(|l| l.collision) > 0 && total(|l| l.half_duplex) > 0);
    for l in &stats {
        let lost = l.out_of_range + l.half_duplex + l.collision + l.late + l.noise + l.burst;
        assert_eq!(l.sent, l.delivered + lost, "{l:?}");
    }
    // Another seed: other send times and losses, and other initial states.
    let mut other = s.clone();
    other.run.seed = 7;
    assert_ne!(run(&other, ControlLaw::Pd, |_, _| {}).frames, a.frames);
}

#[test]
fn bad_modem_values_are_one_line_errors_naming_the_key() {
    let tdma = shipped_text("paper-tdma-modem");
    let cases: &[(&str, &str, &str, &str)] = &[
        ("max_range = 2000.0", "max_range = -1.0", "channel.modem.max_range", "> 0"),
        ("bit_rate = 520.6779661016949", "bit_rate = 0.0", "channel.modem.bit_rate", "> 0"),
        ("frame_bytes = 192", "frame_bytes = 0", "channel.modem.frame_bytes", "1 to"),
        ("frame_bytes = 192", "frame_bytes = 100000000", "channel.modem.frame_bytes", "1 to"),
        ("sound_speed = 1500.0", "sound_speed = nan", "channel.modem.sound_speed", "finite"),
        ("slot = 4.0", "slot = 3.0", "channel.modem.mac.slot", "frame takes 3.25"),
        ("slot = 4.0", "slot = 4.003", "channel.modem.mac", "whole number of control periods"),
        ("order = [0, 1, 2, 3, 4]", "order = [0, 1, 2, 3, 9]", "channel.modem.mac.order", "vehicle 9"),
        ("order = [0, 1, 2, 3, 4]", "order = [0, 1, 1, 3, 4]", "channel.modem.mac.order", "twice"),
        ("order = [0, 1, 2, 3, 4]", "order = []", "channel.modem.mac.order", "empty"),
        (
            "model = \"modem\"",
            "model = \"modem\"\ndelay = { kind = \"constant\", value = 1.0 }",
            "channel.delay",
            "remove it",
        ),
        ("model = \"modem\"", "model = \"paper\"", "channel.modem", "add model = \"modem\""),
        ("modes = [", "rate = 0.5\nmodes = [", "topology.rate", "MAC"),
        ("modes = [", "switching_ends = 800.0\nmodes = [", "topology.switching_ends", "MAC"),
        (
            "mac = { kind = \"tdma\", slot = 4.0, guard = 0.75, order = [0, 1, 2, 3, 4] }",
            "mac = { kind = \"aloha\", cycle = 4.0 }",
            "channel.modem.mac.cycle",
            "lengthen the cycle",
        ),
        ("mac = { kind = \"tdma\"", "mac = { kind = \"csma\"", "", "csma"),
    ];
    for (k, (from, to, key, says)) in cases.iter().enumerate() {
        let e = error_of(&format!("modem-bad-{k}"), &edited(&tdma, from, to));
        assert!(e.contains(key) && e.contains(says), "case {k} ({to}): {e}");
    }
    let aloha = shipped_text("paper-aloha-modem");
    for (k, (from, to, key)) in [
        ("mean_burst = 2.0", "bad_to_good = 1.5", "channel.modem.loss.bad_to_good"),
        ("mean_burst = 2.0", "mean_burst = 0.5", "channel.modem.loss.mean_burst"),
        ("mean_burst = 2.0", "mean_burst = 2.0\nbad_to_good = 0.5", "exactly one of bad_to_good"),
        ("good_to_bad = 0.0555555555555556", "good_to_bad = 0.0", "channel.modem.loss"),
        ("frequency_khz = 25.0", "frequency_khz = -25.0", "channel.modem.snr.frequency_khz"),
        ("source_level_db = 175.0", "source_level_db = inf", "channel.modem.snr.source_level_db"),
    ]
    .iter()
    .enumerate()
    {
        let mut text = edited(&aloha, from, to);
        if *key == "channel.modem.loss" {
            text = edited(&text, "mean_burst = 2.0", "bad_to_good = 0.0");
        }
        let e = error_of(&format!("modem-bad-aloha-{k}"), &text);
        assert!(e.contains(key), "case {k} ({to}): {e}");
    }
    // A cycle of one control period (tiny fast frames) over 2·10⁷ steps: 8·10⁷ frames to
    // record, more than the bound.
    let fast = [
        ("duration = 1000.0", "duration = 1000000.0"),
        ("record_every = 4", "record_every = 100"),
        ("preamble = 0.30", "preamble = 0.0"),
        ("bit_rate = 520.6779661016949", "bit_rate = 1e9"),
        ("slot = 4.0, guard = 0.75", "slot = 0.01, guard = 0.0"),
    ]
    .iter()
    .fold(tdma.clone(), |t, (a, b)| edited(&t, a, b));
    let e = error_of("modem-too-many-cycles", &fast);
    assert!(e.contains("channel.modem.mac") && e.contains("lengthen the cycle"), "{e}");
    // The paper's channel without a delay names the key and both ways out.
    let paper = paper_text();
    let start = paper.find("delay = {").unwrap();
    let end = start + paper[start..].find('\n').unwrap();
    let e = error_of("paper-no-delay", &format!("{}{}", &paper[..start], &paper[end..]));
    assert!(e.contains("channel.delay") && e.contains("modem"), "{e}");
}

/// `formation-sim run --certify` says each law's verdict as data in summary.json
/// (`certify::RunVerdict`, docs/certification.md §7.1): the paper's short run certified,
/// the ALOHA channel refused as a channel the certificate does not cover, with its line.
#[test]
fn run_certify_writes_the_verdict_as_data() {
    let summary = |name: &str, text: &str| -> serde_json::Value {
        let dir = temp_dir(name);
        load_text(&dir, text).unwrap();
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_formation-sim"))
            .args(["run", dir.join("scenario.toml").to_str().unwrap(), "--certify", "--json", "--controller", "pd"])
            .args(["--out", dir.join("run").to_str().unwrap()])
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let paper = edited(
        &edited(&paper_text(), "duration = 1000.0", "duration = 20.0"),
        "switching_ends = 800.0",
        "switching_ends = 10.0",
    );
    let v = summary("certify-paper", &paper);
    assert_eq!(v["controllers"][0]["certificate"], serde_json::json!({ "verdict": "certified", "law": "pd" }), "{v}");
    let aloha = edited(&shipped_text("paper-aloha-modem"), "duration = 1000.0", "duration = 40.0");
    let v = summary("certify-aloha", &aloha);
    let c = &v["controllers"][0]["certificate"];
    assert_eq!(
        (&c["verdict"], &c["kind"], &c["channel"]["gap"]),
        (&"not_certified".into(), &"channel_not_covered".into(), &"aloha".into()),
        "{v}"
    );
    let line = c["reason"].as_str().unwrap();
    assert!(line.starts_with("the modem channel is beyond the certificate: the ALOHA channel loses frames"), "{line}");
}
