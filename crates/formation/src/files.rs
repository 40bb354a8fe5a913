//! The one place the library touches the file system: reading scenario and vehicle
//! files. A scenario names its vehicle file relative to itself.

use crate::scenario::{parse_scenario, parse_vehicle, Scenario, ScenarioError};
use std::path::Path;

fn read(path: &Path) -> Result<String, ScenarioError> {
    std::fs::read_to_string(path)
        .map_err(|e| ScenarioError::Io { path: path.display().to_string(), reason: e.to_string() })
}

/// Loads and validates a scenario file and the vehicle file it names.
pub fn load_scenario(path: &Path) -> Result<Scenario, ScenarioError> {
    let text = read(path)?;
    let file = path.display().to_string();
    // Only the `vehicle` key is needed before the full parse.
    let table: toml::Table = toml::from_str(&text).map_err(|e| crate::scenario::syntax(&file, &text, e))?;
    let vehicle_name = table.get("vehicle").and_then(|v| v.as_str()).ok_or_else(|| ScenarioError::Invalid {
        file: file.clone(),
        key: "vehicle".into(),
        problem: "is missing or not a string; name the vehicle file, e.g. vehicle = \"vehicles/paper-auv.toml\"".into(),
    })?;
    let vehicle_path = path.parent().unwrap_or(Path::new(".")).join(vehicle_name);
    let vehicle = parse_vehicle(&vehicle_path.display().to_string(), &read(&vehicle_path)?)?;
    parse_scenario(&file, &text, vehicle)
}
