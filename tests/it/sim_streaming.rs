//! `formation-sim run` streams its rows to the CSV files as the run makes them (issue 23:
//! it kept every row in memory, 276 MB at 20 000 s). The files must be the very bytes the
//! in-memory run writes: here they are compared with `write_vehicle_csv` of
//! `formation::sim::run`, for the paper channel and a modem one, every controller.

use crate::common::*;
use std::process::Command;

fn streamed_equals_in_memory(name: &str, base: &str, duration: f64) {
    let dir = temp_dir(name);
    let text = std::fs::read_to_string(repo().join("scenarios").join(base))
        .unwrap()
        .replace("duration = 1000.0", &format!("duration = {duration:.1}"))
        .replace("switching_ends = 800.0", &format!("switching_ends = {:.1}", duration * 2.0 / 3.0));
    let s = load_text(&dir, &text).unwrap();
    let run = dir.join("run");
    let sim = Command::new(env!("CARGO_BIN_EXE_formation-sim"))
        .args(["run", dir.join("scenario.toml").to_str().unwrap(), "--out", run.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(sim.status.success(), "{}", String::from_utf8_lossy(&sim.stderr));
    for &kind in &s.run.controllers {
        let o = formation::sim::run(&s, kind, |_, _| {});
        assert!(!o.records[0].is_empty());
        for (id, records) in o.records.iter().enumerate() {
            let mut want = Vec::new();
            let errors = if id == 0 { None } else { Some(o.errors[id - 1].as_slice()) };
            formation::record::write_vehicle_csv(&mut want, records, &o.channel, errors).unwrap();
            let path = run.join(kind.name()).join(format!("auv{id}.csv"));
            let got = std::fs::read(&path).unwrap();
            assert!(
                got == want,
                "{}: not the in-memory run's bytes ({} vs {} bytes)",
                path.display(),
                got.len(),
                want.len()
            );
        }
        let frames = run.join(kind.name()).join("frames.csv");
        match o.link_stats {
            Some(_) => {
                let text = std::fs::read_to_string(&frames).unwrap();
                assert_eq!(text.lines().count(), o.frames.len() + 1, "one row per frame");
                assert!(!o.frames.is_empty());
                for (line, f) in text.lines().skip(1).zip(&o.frames) {
                    let head: Vec<&str> = line.split(',').take(5).collect();
                    let want = [
                        f.cycle.to_string(),
                        f.from.to_string(),
                        f.to.to_string(),
                        f.sent_at.to_string(),
                        f.arrives_at.to_string(),
                    ];
                    assert_eq!(head, want, "{line}");
                }
            }
            None => assert!(!frames.exists(), "no frames.csv without a modem channel"),
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn streamed_time_series_are_the_in_memory_runs_bytes() {
    streamed_equals_in_memory("stream-paper", "paper.toml", 30.0);
}

#[test]
fn streamed_time_series_and_frames_of_a_modem_channel_are_the_in_memory_runs() {
    streamed_equals_in_memory("stream-modem", "paper-tdma-modem.toml", 60.0);
}
