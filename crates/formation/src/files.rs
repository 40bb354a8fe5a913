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
    let (text, vehicle) = scenario_parts(path)?;
    parse_scenario(&path.display().to_string(), &text, vehicle)
}

/// A campaign file (`crate::campaign`) and what its runs are made of: the base
/// scenario's path (relative to the campaign file) and text, and the vehicle it names.
pub struct CampaignFiles {
    pub campaign: crate::campaign::Campaign,
    pub campaign_text: String,
    pub base_path: std::path::PathBuf,
    pub base_text: String,
    pub vehicle: crate::scenario::VehicleFile,
}

/// Loads a campaign file, its base scenario's text and vehicle file. The base scenario is
/// not validated here (a run's values may be what makes it valid); each run's is.
pub fn load_campaign(path: &Path) -> Result<CampaignFiles, crate::campaign::CampaignError> {
    use crate::campaign::CampaignError;
    let io = |e: ScenarioError| CampaignError::Invalid {
        file: path.display().to_string(),
        key: "scenario".into(),
        problem: format!("cannot be loaded: {e}"),
    };
    let campaign_text = read(path).map_err(|e| CampaignError::Invalid {
        file: path.display().to_string(),
        key: "(file)".into(),
        problem: e.to_string(),
    })?;
    let campaign = crate::campaign::parse_campaign(&path.display().to_string(), &campaign_text)?;
    let base_path = path.parent().unwrap_or(Path::new(".")).join(&campaign.scenario);
    let (base_text, vehicle) = scenario_parts(&base_path).map_err(io)?;
    Ok(CampaignFiles { campaign, campaign_text, base_path, base_text, vehicle })
}

/// A scenario file's text and the vehicle file it names, parsed.
fn scenario_parts(path: &Path) -> Result<(String, crate::scenario::VehicleFile), ScenarioError> {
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
    Ok((text, vehicle))
}
