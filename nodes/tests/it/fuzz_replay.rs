//! The fuzz targets' kept inputs (fuzz/regressions/<target>/: every crash a fuzzer found,
//! once fixed, and seeds worth keeping), replayed on stable through the same bodies the
//! cargo-fuzz targets run (fuzz/bodies.rs). A failure here is a fuzzer finding come back.
//! docs/fuzzing.md says how to run the fuzzers themselves (nightly, scripts/bench-fuzz.sh).

#[path = "../../../fuzz/bodies.rs"]
mod bodies;

use std::path::Path;

type Body = fn(&[u8]);

const TARGETS: [(&str, Body); 6] = [
    ("scenario", bodies::scenario),
    ("vehicle_file", bodies::vehicle_file),
    ("campaign", bodies::campaign),
    ("message", bodies::message),
    ("bag", bodies::bag),
    ("live_request", bodies::live_request),
];

fn root() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

/// Every file of `dir`, sorted (none when the directory does not exist).
fn files(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_file()).collect())
        .unwrap_or_default();
    v.sort();
    v
}

#[test]
fn kept_fuzz_inputs_replay_without_a_panic() {
    let mut replayed = 0;
    for (target, body) in TARGETS {
        for file in files(&root().join("fuzz/regressions").join(target)) {
            let data = std::fs::read(&file).unwrap();
            let outcome = std::panic::catch_unwind(|| body(&data));
            assert!(outcome.is_ok(), "fuzz target {target}: {} panics again", file.display());
            replayed += 1;
        }
    }
    assert!(replayed > 0, "no kept inputs under fuzz/regressions/");
    eprintln!("{replayed} kept fuzz inputs replayed");
}

/// The shipped files go through the same bodies (they are the fuzzers' seeds), and the
/// bodies accept them: a body that refused everything would fuzz nothing.
#[test]
fn shipped_files_are_accepted_by_the_fuzz_bodies() {
    let vehicle = std::fs::read_to_string(root().join("scenarios/vehicles/paper-auv.toml")).unwrap();
    let v = formation::scenario::parse_vehicle("paper-auv.toml", &vehicle).unwrap();
    let mut seen = 0;
    for file in files(&root().join("scenarios")) {
        let text = std::fs::read(&file).unwrap();
        bodies::scenario(&text);
        let name = file.file_name().unwrap().to_string_lossy().to_string();
        let parsed = formation::scenario::parse_scenario(&name, std::str::from_utf8(&text).unwrap(), v.clone());
        // Shipped scenarios that name a vehicle file of their own resolve it through
        // `files::load_scenario`; here only the paper vehicle is at hand.
        if parsed.is_ok() {
            seen += 1;
        }
    }
    assert!(seen >= 3, "only {seen} shipped scenarios parse with the paper vehicle");
    for file in files(&root().join("scenarios/campaigns")) {
        let text = std::fs::read(&file).unwrap();
        bodies::campaign(&text);
        let name = file.file_name().unwrap().to_string_lossy().to_string();
        formation::campaign::parse_campaign(&name, std::str::from_utf8(&text).unwrap())
            .unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    }
}
