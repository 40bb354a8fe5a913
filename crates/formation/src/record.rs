//! Time-series output: one CSV table per vehicle, written to any `io::Write` (the
//! callers own the files). Numbers use Rust's shortest round-trip form, so a reader
//! gets back the exact f64 and two runs can be compared to the last bit.

use crate::model::Actuators;
use crate::topology::ActiveTopology;
use crate::Vector5;
use std::io::{self, Write};

/// What one agent did at one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepRecord {
    pub step: u64,
    pub time: f64,
    pub eta: Vector5,
    pub eta_dot: Vector5,
    pub eta_ddot: Vector5,
    /// Body velocity ν.
    pub nu: Vector5,
    /// Linearized control input U.
    pub u_cmd: Vector5,
    /// Applied actuator inputs (T_u, T_v, T_w in N; δ_s, δ_r in rad).
    pub actuators: Actuators,
    pub saturated: u8,
    pub authority: u8,
    /// Deliveries used (links heard) at this step.
    pub heard: u8,
}

/// Column names, in order; angles in rad except the rudder columns (deg).
pub const COLUMNS: &str = "t,x,y,z,theta,psi,x_dot,y_dot,z_dot,theta_dot,psi_dot,x_ddot,y_ddot,z_ddot,theta_ddot,psi_ddot,\
u,v,w,q,r,U_x,U_y,U_z,U_theta,U_psi,T_u,T_v,T_w,delta_s_deg,delta_r_deg,saturated,authority,heard,topology,delay,formation_error";

/// Channel state at a recorded step: topology in force and delay τ(t).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChannelState {
    pub active: ActiveTopology,
    pub delay: f64,
}

/// Writes the header and one row per record. `formation_error` is None for the leader
/// or where the writer does not know the leader's state.
pub fn write_vehicle_csv(
    w: &mut impl Write,
    records: &[StepRecord],
    channel: &[ChannelState],
    formation_error: Option<&[f64]>,
) -> io::Result<()> {
    write_vehicle_header(w)?;
    for (k, r) in records.iter().enumerate() {
        write_vehicle_row(w, r, channel[k], formation_error.map(|e| e[k]))?;
    }
    Ok(())
}

/// The header line of a vehicle table ([`COLUMNS`]).
pub fn write_vehicle_header(w: &mut impl Write) -> io::Result<()> {
    writeln!(w, "{COLUMNS}")
}

/// One row of a vehicle table: a record, the channel state at its step, and the
/// formation error (None: written 0, as for the leader).
pub fn write_vehicle_row(
    w: &mut impl Write,
    r: &StepRecord,
    c: ChannelState,
    formation_error: Option<f64>,
) -> io::Result<()> {
    write!(w, "{}", r.time)?;
    for v in [&r.eta, &r.eta_dot, &r.eta_ddot, &r.nu, &r.u_cmd] {
        for x in v.iter() {
            write!(w, ",{x}")?;
        }
    }
    for x in r.actuators.iter().take(3) {
        write!(w, ",{x}")?;
    }
    for x in r.actuators.iter().skip(3) {
        write!(w, ",{}", x.to_degrees())?;
    }
    let err = formation_error.unwrap_or(0.0);
    writeln!(w, ",{},{},{},{},{},{err}", r.saturated, r.authority, r.heard, c.active.number(), c.delay)
}
