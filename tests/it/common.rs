//! Helpers shared by the integration tests.
#![allow(dead_code)]

use formation::scenario::Scenario;
use std::path::{Path, PathBuf};

pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn paper() -> Scenario {
    formation::files::load_scenario(&repo().join("scenarios/paper.toml")).expect("paper scenario loads")
}

/// Writes `text` as a scenario next to a copy of the paper vehicle file and loads it.
pub fn load_text(dir: &Path, text: &str) -> Result<Scenario, String> {
    std::fs::create_dir_all(dir.join("vehicles")).unwrap();
    std::fs::copy(repo().join("scenarios/vehicles/paper-auv.toml"), dir.join("vehicles/paper-auv.toml")).unwrap();
    let path = dir.join("scenario.toml");
    std::fs::write(&path, text).unwrap();
    formation::files::load_scenario(&path).map_err(|e| e.to_string())
}

pub fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("auv-formation-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

pub fn paper_text() -> String {
    std::fs::read_to_string(repo().join("scenarios/paper.toml")).unwrap()
}
