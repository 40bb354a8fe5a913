//! What a run keeps and what it costs, once its size is known from every section: the
//! recorded rows, the modems' work per cycle, and the work of the whole run
//! ([`run_work`]), each against its bound in [`super::limits`].

use super::checks::invalid;
use super::{limits, ChannelModel, RunSettings, Scenario, ScenarioError};
use crate::channel::ChannelTiming;
use crate::topology::TopologySet;

/// Work of one run of a scenario for one controller, in units of about one RK4 substep
/// of one vehicle: per control step, every vehicle computes its control (one unit),
/// integrates `substeps` substeps and scans the links of the mode in force for those
/// into it ([`limits::LINK_SCANS_PER_UNIT`] a unit). Saturates instead of overflowing.
pub fn run_work(steps: u64, vehicles: u64, substeps: u64, links: u64) -> u64 {
    let per_vehicle_step = 1u64.saturating_add(substeps).saturating_add(links.div_ceil(limits::LINK_SCANS_PER_UNIT));
    steps.saturating_mul(vehicles).saturating_mul(per_vehicle_step)
}

/// Links of the largest graph of a topology set (a mode or the union).
fn largest_mode_links(topology: &TopologySet) -> usize {
    topology.modes.iter().chain([&topology.union]).map(|m| m.links.len()).max().unwrap_or(0)
}

impl Scenario {
    /// [`run_work`] of this scenario, for one controller.
    pub fn work(&self) -> u64 {
        let links = largest_mode_links(&self.topology) as u64;
        run_work(self.run.steps(), self.vehicles() as u64, self.run.substeps() as u64, links)
    }
}

/// The sizes of a run, from its checked sections.
pub(super) struct RunSize<'a> {
    pub(super) run: &'a RunSettings,
    pub(super) followers: usize,
    pub(super) channel: &'a ChannelTiming,
    pub(super) model: &'a ChannelModel,
    pub(super) topology: &'a TopologySet,
}

impl RunSize<'_> {
    /// Each bound of a whole run: recorded rows, the modems' work, the run's work.
    pub(super) fn check(&self, file: &str) -> Result<(), ScenarioError> {
        self.check_recorded_rows(file)?;
        self.check_modem_work(file)?;
        self.check_work(file)
    }

    fn vehicles(&self) -> u64 {
        self.followers as u64 + 1
    }

    fn check_recorded_rows(&self, file: &str) -> Result<(), ScenarioError> {
        let (steps, every, vehicles) = (self.run.steps(), self.run.record_every, self.vehicles());
        let recorded_rows = steps.div_ceil(every).saturating_mul(vehicles);
        if recorded_rows > limits::MAX_RECORDED_ROWS {
            let fewer = (steps * vehicles).div_ceil(limits::MAX_RECORDED_ROWS);
            return Err(invalid(
                file,
                "run.record_every",
                format!(
                    "is {every}: the run would keep {recorded_rows} rows ({steps} steps / {every} × {vehicles} vehicles), more than the {} allowed; record every {fewer} steps or more",
                    limits::MAX_RECORDED_ROWS
                ),
            ));
        }
        Ok(())
    }

    /// The modems' work and record per cycle: every pair of vehicles (arrivals and
    /// interference) and one frame per listening link.
    fn check_modem_work(&self, file: &str) -> Result<(), ScenarioError> {
        let (ChannelModel::Modem(m), Some(c)) = (self.model, self.channel.cycle_steps()) else {
            return Ok(());
        };
        let vehicles = self.vehicles();
        let cycles = self.run.steps() / c;
        let pairs = vehicles * vehicles;
        let links = self.topology.union.links.len() as u64;
        if cycles.saturating_mul(pairs) > limits::MAX_WORK || cycles.saturating_mul(links) > limits::MAX_RECORDED_ROWS {
            return Err(invalid(
                file,
                "channel.modem.mac",
                format!(
                    "gives a cycle of {} s: {cycles} cycles × {vehicles}² vehicle pairs and {links} links per cycle exceed the bounds ({:e} pair checks, {} recorded frames; docs/model.md, Scenario limits); lengthen the cycle or shorten the run",
                    m.cycle(),
                    limits::MAX_WORK as f64,
                    limits::MAX_RECORDED_ROWS
                ),
            ));
        }
        Ok(())
    }

    fn check_work(&self, file: &str) -> Result<(), ScenarioError> {
        let (steps, vehicles, substeps) = (self.run.steps(), self.vehicles(), self.run.substeps() as u64);
        let largest_mode = largest_mode_links(self.topology);
        let work = run_work(steps, vehicles, substeps, largest_mode as u64);
        if work > limits::MAX_WORK {
            return Err(invalid(
                file,
                "run.duration",
                format!(
                    "is {} s: {steps} steps × {vehicles} vehicles with {substeps} substeps and up to {largest_mode} links are {work:e} units of work per controller (about one RK4 substep each), more than the {:e} allowed (docs/model.md, Scenario limits); shorten the run or use fewer followers or links",
                    self.run.duration,
                    limits::MAX_WORK as f64
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_work_counts_control_substeps_and_link_scans_and_saturates() {
        // The paper: 20 000 steps × 5 vehicles × (1 control + 2 substeps + ⌈4 links / 128⌉).
        assert_eq!(run_work(20_000, 5, 2, 4), 20_000 * 5 * 4);
        assert_eq!(run_work(1, 1, 0, 129), 1 + 2);
        assert_eq!(run_work(u64::MAX, 2, 1, 0), u64::MAX);
        assert_eq!(run_work(3, 2, u64::MAX, u64::MAX), u64::MAX);
    }
}
