//! Run metrics. The formation error of follower i at t is ‖p_i(t) − p_0(t) − d_i‖, the
//! distance (m) between its position and its slot next to the leader, from the true,
//! undelayed states. Convergence time: the first time after which the error stays
//! below the threshold to the end of the run (none if it ends above); the gathering
//! time is the same for the coarser gathering threshold. Steady-state error: RMS of the
//! error over the final window. Heading error: ψ_i − ψ_0 wrapped, at the end.

use crate::record::StepRecord;
use crate::scenario::Scenario;
use crate::Vector5;
use serde::Serialize;

#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct FollowerMetrics {
    pub id: usize,
    /// s; None if the run ends above the threshold.
    pub convergence_time: Option<f64>,
    /// Same for the gathering threshold (s).
    pub gathering_time: Option<f64>,
    /// ψ_i − ψ_0 at the end of the run (deg).
    pub final_heading_error_deg: f64,
    /// RMS formation error over the final window (m).
    pub steady_state_error: f64,
    pub final_error: f64,
    pub max_error: f64,
    /// Peak |T_u|, |T_v|, |T_w| (N).
    pub peak_thrust: [f64; 3],
    /// Peak |δ_s|, |δ_r| (deg).
    pub peak_fin_angle_deg: [f64; 2],
    /// Share of steps with any actuator at its limit.
    pub saturated_share: f64,
    /// Last time any actuator was at its limit (s).
    pub last_saturated: Option<f64>,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Metrics {
    pub followers: Vec<FollowerMetrics>,
    /// Time after which every follower stays converged (the largest of theirs).
    pub formation_convergence_time: Option<f64>,
    /// Leader's RMS distance to its path over the whole run (m).
    pub leader_tracking_rms: f64,
}

pub struct MetricsAccumulator {
    offsets: Vec<crate::Vector5>,
    threshold: f64,
    gathering: f64,
    window_start: f64,
    period: f64,
    leader_path: crate::path::Helix,
    per: Vec<FollowerMetrics>,
    last_violation: Vec<Option<f64>>,
    last_scattered: Vec<Option<f64>>,
    sq_sum: Vec<f64>,
    window_count: u64,
    saturated_steps: Vec<u64>,
    steps: u64,
    leader_sq: f64,
}

impl MetricsAccumulator {
    pub fn new(s: &Scenario) -> Self {
        let n = s.followers();
        Self {
            offsets: s.offsets.clone(),
            threshold: s.metrics.convergence_threshold,
            gathering: s.metrics.gathering_threshold,
            window_start: s.run.duration - s.metrics.steady_state_window,
            period: s.run.control_period,
            leader_path: s.leader.path,
            per: (1..=n).map(|id| FollowerMetrics { id, ..Default::default() }).collect(),
            last_violation: vec![None; n],
            last_scattered: vec![None; n],
            sq_sum: vec![0.0; n],
            window_count: 0,
            saturated_steps: vec![0; n],
            steps: 0,
            leader_sq: 0.0,
        }
    }

    /// Adds one step of all vehicles (index = id); returns the followers' errors.
    pub fn add(&mut self, records: &[StepRecord]) -> Vec<f64> {
        let leader = &records[0];
        let t = leader.time;
        let reference = self.leader_path.at(t);
        self.leader_sq += (leader.eta.fixed_rows::<3>(0) - reference.eta.fixed_rows::<3>(0)).norm_squared();
        let in_window = t >= self.window_start - 1e-9;
        if in_window {
            self.window_count += 1;
        }
        self.steps += 1;
        let mut errors = Vec::with_capacity(self.per.len());
        for (k, m) in self.per.iter_mut().enumerate() {
            let r = &records[k + 1];
            let e = formation_error(&leader.eta, &r.eta, &self.offsets[k + 1]);
            errors.push(e);
            m.final_error = e;
            m.max_error = m.max_error.max(e);
            if e >= self.threshold {
                self.last_violation[k] = Some(t);
            }
            if e >= self.gathering {
                self.last_scattered[k] = Some(t);
            }
            m.final_heading_error_deg = crate::wrap_angle(r.eta[4] - leader.eta[4]).to_degrees();
            if in_window {
                self.sq_sum[k] += e * e;
            }
            for i in 0..3 {
                m.peak_thrust[i] = m.peak_thrust[i].max(r.actuators[i].abs());
            }
            for i in 0..2 {
                m.peak_fin_angle_deg[i] = m.peak_fin_angle_deg[i].max(r.actuators[3 + i].abs().to_degrees());
            }
            if r.saturated != 0 {
                self.saturated_steps[k] += 1;
                m.last_saturated = Some(t);
            }
        }
        errors
    }

    pub fn finish(mut self) -> Metrics {
        let end = self.steps as f64 * self.period;
        for (k, m) in self.per.iter_mut().enumerate() {
            let settled = |last: Option<f64>| match last {
                None => Some(0.0),
                Some(t) if t + self.period < end - 1e-9 => Some(t + self.period),
                Some(_) => None,
            };
            m.convergence_time = settled(self.last_violation[k]);
            m.gathering_time = settled(self.last_scattered[k]);
            m.steady_state_error = (self.sq_sum[k] / self.window_count.max(1) as f64).sqrt();
            m.saturated_share = self.saturated_steps[k] as f64 / self.steps.max(1) as f64;
        }
        let formation_convergence_time =
            self.per.iter().map(|m| m.convergence_time).try_fold(0.0f64, |acc, t| t.map(|t| acc.max(t)));
        Metrics {
            followers: self.per,
            formation_convergence_time,
            leader_tracking_rms: (self.leader_sq / self.steps.max(1) as f64).sqrt(),
        }
    }
}

fn fmt_time(t: Option<f64>) -> String {
    t.map(|t| format!("{t:.1} s")).unwrap_or_else(|| "never".into())
}

/// The run summary as Markdown: one row per controller and follower (times, errors,
/// peaks, saturation), then the formation's convergence per controller. `runs` holds
/// (controller name, its metrics, wall time if measured).
/// Formation error ‖p_i − p_0 − d_i‖ (m) of a follower at pose `eta` with offset `offset`
/// from the leader at `leader`: position only.
pub fn formation_error(leader: &Vector5, eta: &Vector5, offset: &Vector5) -> f64 {
    let slot = leader + offset;
    (eta.fixed_rows::<3>(0) - slot.fixed_rows::<3>(0)).norm()
}

pub fn summary_markdown(s: &Scenario, runs: &[(&str, &Metrics, Option<f64>)]) -> String {
    let mut out = format!(
        "# {} — {} s, {} followers, α = {}, β = {}, γ = {}\n\nGathered / converged after: the first time after which the formation \
         error stays below the band to the end of the run. Steady state: RMS error over the last {} s.\n\n",
        s.name,
        s.run.duration,
        s.followers(),
        s.gains.alpha,
        s.gains.beta,
        s.gains.gamma,
        s.metrics.steady_state_window
    );
    out += "| controller | follower | gathered (< {g} m) after | converged (< {c} m) after | steady-state error (m) | max error (m) | final heading error (°) | peak T_u, T_v, T_w (N) | peak δ_s, δ_r (°) | time saturated | last saturated |\n"
        .replace("{g}", &s.metrics.gathering_threshold.to_string())
        .replace("{c}", &s.metrics.convergence_threshold.to_string())
        .as_str();
    out += "|---|---|---|---|---|---|---|---|---|---|---|\n";
    for (name, metrics, _) in runs {
        for f in &metrics.followers {
            out += &format!(
                "| {} | {} | {} | {} | {:.4} | {:.2} | {:.3} | {:.0}, {:.0}, {:.0} | {:.1}, {:.1} | {:.1} % | {} |\n",
                name,
                f.id,
                fmt_time(f.gathering_time),
                fmt_time(f.convergence_time),
                f.steady_state_error,
                f.max_error,
                f.final_heading_error_deg,
                f.peak_thrust[0],
                f.peak_thrust[1],
                f.peak_thrust[2],
                f.peak_fin_angle_deg[0],
                f.peak_fin_angle_deg[1],
                100.0 * f.saturated_share,
                fmt_time(f.last_saturated)
            );
        }
    }
    out += "\n";
    for (name, metrics, wall) in runs {
        let wall = wall.map(|w| format!("; wall time {w:.2} s")).unwrap_or_default();
        out += &format!(
            "- {name}: formation converged after {}; leader's RMS distance to its path {:.3} m{wall}\n",
            fmt_time(metrics.formation_convergence_time),
            metrics.leader_tracking_rms,
        );
    }
    out
}
