//! The vehicle file (`scenario.vehicle`): the hull inputs and the coefficients derived
//! from them (docs/vehicle.md), checked against each other on every load.

use super::checks::{check_lengths, invalid, syntax};
use super::ScenarioError;
use crate::model::{HullSpec, VehicleParams};
use serde::{Deserialize, Serialize};

/// Vehicle file: the hull inputs and the coefficients derived from them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleFile {
    pub hull: HullSpec,
    pub derived: VehicleParams,
}

/// Parses and checks a vehicle file.
pub fn parse_vehicle(file: &str, text: &str) -> Result<VehicleFile, ScenarioError> {
    let vf: VehicleFile = toml::from_str(text).map_err(|e| syntax(file, text, e))?;
    check_lengths(file, text, &vf)?;
    let h = &vf.hull;
    let checks: [(&str, f64, bool); 17] = [
        ("hull.mass", h.mass, h.mass > 0.0),
        ("hull.length", h.length, h.length > 0.0),
        ("hull.water_density", h.water_density, h.water_density > 0.0),
        ("hull.gravity", h.gravity, h.gravity > 0.0),
        ("hull.buoyancy_ratio", h.buoyancy_ratio, h.buoyancy_ratio > 0.0),
        ("hull.metacentric_height", h.metacentric_height, h.metacentric_height >= 0.0),
        ("hull.top_speed", h.top_speed, h.top_speed > 0.0),
        ("hull.surge_linear_drag_share", h.surge_linear_drag_share, (0.0..=1.0).contains(&h.surge_linear_drag_share)),
        ("hull.crossflow_drag_coefficient", h.crossflow_drag_coefficient, h.crossflow_drag_coefficient >= 0.0),
        ("hull.sway_heave_time_constant", h.sway_heave_time_constant, h.sway_heave_time_constant > 0.0),
        ("hull.pitch_damping_ratio", h.pitch_damping_ratio, h.pitch_damping_ratio >= 0.0),
        ("hull.yaw_time_constant", h.yaw_time_constant, h.yaw_time_constant > 0.0),
        ("hull.fin_area", h.fin_area, h.fin_area > 0.0),
        ("hull.fin_aspect_ratio", h.fin_aspect_ratio, h.fin_aspect_ratio > 0.0),
        ("hull.fin_arm", h.fin_arm, h.fin_arm > 0.0),
        ("hull.max_thrust", h.max_thrust, h.max_thrust > 0.0),
        ("hull.max_fin_angle_deg", h.max_fin_angle_deg, h.max_fin_angle_deg > 0.0 && h.max_fin_angle_deg < 90.0),
    ];
    for (key, value, ok) in checks {
        if !value.is_finite() || !ok {
            return Err(invalid(
                file,
                key,
                format!("is {value}; it must be a finite, physically meaningful value (see docs/vehicle.md)"),
            ));
        }
    }
    if !(h.min_fin_speed.is_finite() && h.min_fin_speed > 0.0) {
        return Err(invalid(file, "hull.min_fin_speed", format!("is {}; it must be > 0 (m/s)", h.min_fin_speed)));
    }
    if 4.0 / 3.0 * std::f64::consts::PI * (h.length / 2.0).powi(3) * h.water_density <= h.mass * h.buoyancy_ratio {
        return Err(invalid(
            file,
            "hull.length",
            "is too short for the mass: the equivalent spheroid would be wider than long".into(),
        ));
    }
    compare_derived(file, &vf.derived, &h.derive())?;
    Ok(vf)
}

fn compare_derived(file: &str, in_file: &VehicleParams, derived: &VehicleParams) -> Result<(), ScenarioError> {
    let a = toml::Value::try_from(in_file).expect("params serialize");
    let b = toml::Value::try_from(derived).expect("params serialize");
    fn walk(key: &str, a: &toml::Value, b: &toml::Value, out: &mut Option<(String, f64, f64)>) {
        match (a, b) {
            (toml::Value::Table(ta), toml::Value::Table(tb)) => {
                for (k, vb) in tb {
                    if let Some(va) = ta.get(k) {
                        walk(&format!("{key}{k}"), va, vb, out);
                    }
                }
            }
            (toml::Value::Array(xa), toml::Value::Array(xb)) => {
                for (i, (va, vb)) in xa.iter().zip(xb).enumerate() {
                    walk(&format!("{key}[{i}]"), va, vb, out);
                }
            }
            _ => {
                let (x, y) = (a.as_float().unwrap_or(f64::NAN), b.as_float().unwrap_or(f64::NAN));
                let ok = (x - y).abs() <= 1e-9 * y.abs().max(1.0) || (x.is_infinite() && x == y);
                if !ok && out.is_none() {
                    *out = Some((key.to_string(), x, y));
                }
            }
        }
    }
    let mut mismatch = None;
    walk("derived.", &a, &b, &mut mismatch);
    match mismatch {
        Some((key, in_file, derived)) => Err(ScenarioError::StaleVehicle { file: file.into(), key, in_file, derived }),
        None => Ok(()),
    }
}

/// The hull of the paper's vehicle (Table 1 plus the documented assumptions). The
/// shipped `scenarios/vehicles/paper-auv.toml` must hold exactly this.
pub fn paper_hull() -> HullSpec {
    HullSpec {
        mass: 5783.1,
        length: 5.0,
        water_density: 1025.0,
        gravity: 9.81,
        buoyancy_ratio: 1.0,
        metacentric_height: 0.1,
        top_speed: 6.0 * 1852.0 / 3600.0,
        surge_linear_drag_share: 0.1,
        crossflow_drag_coefficient: 1.1,
        sway_heave_time_constant: 20.0,
        pitch_damping_ratio: 0.8,
        yaw_time_constant: 5.0,
        fin_area: 1.5,
        fin_aspect_ratio: 2.0,
        fin_arm: 2.25,
        max_thrust: 1000.0,
        max_fin_angle_deg: 35.0,
        min_fin_speed: 0.2,
    }
}

/// The vehicle file for a hull, as `formation-sim vehicle --write` produces it.
pub fn vehicle_file_text(hull: &HullSpec) -> String {
    let vf = VehicleFile { hull: hull.clone(), derived: hull.derive() };
    format!(
        "# AUV model coefficients. [hull] holds the inputs (paper Table 1 and documented\n\
         # assumptions); [derived] is computed from it by `formation-sim vehicle --write`\n\
         # and checked on every load. Derivation: docs/vehicle.md. SI units, angles in rad\n\
         # unless the key says _deg.\n\n{}",
        toml::to_string(&vf).expect("vehicle serializes")
    )
}
