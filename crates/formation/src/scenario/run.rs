//! `[run]`: how long, on which grid, with which seed and laws, recorded how often.

use super::checks::{invalid, positive};
use super::{limits, ScenarioError};
use crate::control::ControlLaw;
use serde::{Deserialize, Serialize};

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawRun {
    duration: f64,
    control_period: f64,
    integration_step: f64,
    seed: u64,
    controllers: Vec<ControlLaw>,
    record_every: u64,
}

#[derive(Clone, Debug, PartialEq)]
pub struct RunSettings {
    pub duration: f64,
    pub control_period: f64,
    pub integration_step: f64,
    pub seed: u64,
    pub controllers: Vec<ControlLaw>,
    pub record_every: u64,
}

impl RunSettings {
    pub fn steps(&self) -> u64 {
        (self.duration / self.control_period).round() as u64
    }
    pub fn substeps(&self) -> u32 {
        (self.control_period / self.integration_step).round() as u32
    }
}

impl RawRun {
    /// `[run]` checked: the grid, the laws, the recording.
    pub(super) fn check(&self, file: &str) -> Result<RunSettings, ScenarioError> {
        positive(file, "run.duration", self.duration)?;
        positive(file, "run.control_period", self.control_period)?;
        positive(file, "run.integration_step", self.integration_step)?;
        self.check_substeps(file)?;
        let steps = self.check_steps(file)?;
        self.check_controllers(file)?;
        self.check_record_every(file, steps)?;
        Ok(RunSettings {
            duration: self.duration,
            control_period: self.control_period,
            integration_step: self.integration_step,
            seed: self.seed,
            controllers: self.controllers.clone(),
            record_every: self.record_every,
        })
    }

    /// The integration step divides the control period, at most `MAX_SUBSTEPS` times.
    fn check_substeps(&self, file: &str) -> Result<(), ScenarioError> {
        let (period, step) = (self.control_period, self.integration_step);
        let ratio = period / step;
        if (ratio - ratio.round()).abs() > 1e-9 * ratio || ratio.round() < 1.0 {
            return Err(invalid(
                file,
                "run.integration_step",
                format!("is {step}; it must divide run.control_period ({period}) a whole number of times"),
            ));
        }
        if ratio.round() > limits::MAX_SUBSTEPS as f64 {
            return Err(invalid(
                file,
                "run.integration_step",
                format!(
                    "is {step} s: {} RK4 substeps per control period of {period} s, more than the {} allowed (the run's time grows with them); give a step of at least {} s",
                    ratio.round(),
                    limits::MAX_SUBSTEPS,
                    period / limits::MAX_SUBSTEPS as f64
                ),
            ));
        }
        Ok(())
    }

    /// The duration is a whole number of control periods, 1 to `MAX_STEPS`; the steps.
    fn check_steps(&self, file: &str) -> Result<u64, ScenarioError> {
        let (duration, period) = (self.duration, self.control_period);
        let steps = duration / period;
        let bad = |problem: String| invalid(file, "run.duration", problem);
        if steps.round() < 1.0 {
            return Err(bad(format!("is {duration} s; a run must last at least one control period ({period} s)")));
        }
        if steps.round() > limits::MAX_STEPS as f64 {
            return Err(bad(format!(
                "is {duration} s: {:e} control steps of {period} s, more than the {} a run may have; shorten it to at most {} s",
                steps.round(),
                limits::MAX_STEPS,
                limits::MAX_STEPS as f64 * period
            )));
        }
        if (steps - steps.round()).abs() > 1e-6 {
            return Err(bad(format!("is {duration}; it must be a whole number of control periods ({period} s)")));
        }
        Ok(steps.round() as u64)
    }

    /// One or more laws, each once (a law's output folder is named after it).
    fn check_controllers(&self, file: &str) -> Result<(), ScenarioError> {
        let laws = &self.controllers;
        if laws.is_empty() {
            return Err(invalid(
                file,
                "run.controllers",
                format!("is empty; list one or more of {}", ControlLaw::names()),
            ));
        }
        for (i, law) in laws.iter().enumerate() {
            if laws[..i].contains(law) {
                return Err(invalid(
                    file,
                    "run.controllers",
                    format!("lists \"{}\" twice; each law runs once (its output folder is named after it)", law.name()),
                ));
            }
        }
        Ok(())
    }

    fn check_record_every(&self, file: &str, steps: u64) -> Result<(), ScenarioError> {
        let every = self.record_every;
        if every == 0 {
            return Err(invalid(file, "run.record_every", "is 0; record every n-th step with n ≥ 1".into()));
        }
        if every > steps {
            return Err(invalid(
                file,
                "run.record_every",
                format!("is {every} but the run has {steps} steps: only step 0 would be recorded; give 1..={steps}"),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PAPER: &str = "duration = 1000.0\ncontrol_period = 0.05\nintegration_step = 0.025\nseed = 1\n\
                         controllers = [\"pd\", \"baseline\"]\nrecord_every = 4\n";

    fn check(text: &str) -> Result<RunSettings, ScenarioError> {
        toml::from_str::<RawRun>(text).unwrap().check("s.toml")
    }

    fn key_of(e: ScenarioError) -> String {
        match e {
            ScenarioError::Invalid { key, .. } => key,
            other => panic!("not a key's error: {other}"),
        }
    }

    #[test]
    fn the_papers_run_gives_its_grid() {
        let r = check(PAPER).unwrap();
        // 1000 s / 0.05 s and 0.05 s / 0.025 s, by hand.
        assert_eq!((r.steps(), r.substeps()), (20_000, 2));
        assert_eq!(r.controllers, [ControlLaw::Pd, ControlLaw::Baseline]);
    }

    #[test]
    fn each_bad_value_names_its_key() {
        for (from, to, key) in [
            ("duration = 1000.0", "duration = -1.0", "run.duration"),
            ("duration = 1000.0", "duration = 0.01", "run.duration"),
            ("duration = 1000.0", "duration = 1000.01", "run.duration"),
            ("duration = 1000.0", "duration = 1e12", "run.duration"),
            ("integration_step = 0.025", "integration_step = 0.03", "run.integration_step"),
            ("integration_step = 0.025", "integration_step = 0.00001", "run.integration_step"),
            ("control_period = 0.05", "control_period = inf", "run.control_period"),
            ("[\"pd\", \"baseline\"]", "[]", "run.controllers"),
            ("[\"pd\", \"baseline\"]", "[\"pd\", \"pd\"]", "run.controllers"),
            ("record_every = 4", "record_every = 0", "run.record_every"),
            ("record_every = 4", "record_every = 20001", "run.record_every"),
        ] {
            let e = check(&PAPER.replace(from, to)).unwrap_err();
            assert!(!e.to_string().contains('\n'), "{e}");
            assert_eq!(key_of(e), key, "{to}");
        }
    }

    #[test]
    fn the_whole_run_may_be_recorded_at_its_last_step() {
        // 20 000 steps: record_every = 20 000 keeps steps 0 and 20 000.
        assert!(check(&PAPER.replace("record_every = 4", "record_every = 20000")).is_ok());
    }
}
