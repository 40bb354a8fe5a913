//! ROS 2 nodes of the AUV formation (project issue 4; docs/distributed.md).
//!
//! Every vehicle runs as its own node and process (`auv-node`), the
//! `acoustic-channel` node sits between them and decides who hears whom when, and
//! `lmi-tool-node` publishes the certified gains. The nodes are thin: all maths is in
//! `formation` (and `certify`), called in the same order as the in-process
//! `formation::sim::run`, so a distributed run gives the same numbers bit for bit.
//!
//! Code map: [`msg`] (Rust mirrors of the messages) → [`convert`] (maths types ↔
//! messages, the only place they meet) → [`lockstep`] (the step protocol's decisions)
//! → [`vehicle_node`], [`channel_node`] (the two sides of the protocol over a
//! [`link`] and an injected time, tested without DDS) → [`ros`] (context, QoS,
//! topics, waiting, the DDS links); `src/bin/*` wire these together.
//!
//! Invariants: this crate holds no maths; time in messages is simulation time t_n =
//! n T; nothing depends on scheduling (see [`lockstep`]); a missing peer ends every
//! node with a named diagnostic and a non-zero exit code, never a silent hang.
#![allow(confusable_idents, mixed_script_confusables)]

pub mod bag;
pub mod channel_node;
pub mod convert;
pub mod counts;
pub mod coverage;
pub mod gains;
pub mod ids;
pub mod link;
pub mod live;
pub mod lockstep;
pub mod msg;
pub mod names;
pub mod ros;
pub mod stall;
pub mod supervision;
pub mod vehicle_node;

/// Exit codes shared by the nodes (documented in docs/distributed.md).
pub mod exit {
    /// Bad arguments or scenario.
    pub const BAD_INPUT: u8 = 2;
    /// The channel aborted the run (another node went missing).
    pub const ABORTED: u8 = 3;
    /// A peer this node waits for did not answer within the timeout.
    pub const TIMEOUT: u8 = 4;
    /// Gains not certified (and `--allow-uncertified` not given).
    pub const NOT_CERTIFIED: u8 = 5;
    /// Middleware failure (participant, topic or file could not be created).
    pub const FAILURE: u8 = 1;
    /// The recorder could not write its bag to the end (file-size limit, disk full, I/O
    /// error); the bag holds what was written (finished, or repairable with
    /// `formation-bag reindex`).
    pub const WRITE_FAILED: u8 = 6;

    /// The exit code of a node's error: [`BAD_INPUT`] when a [`super::Usage`] error is in
    /// its chain (a bad flag, variable or keystore named on the command line), else
    /// [`FAILURE`].
    pub fn of_error(e: &anyhow::Error) -> u8 {
        if e.downcast_ref::<super::Usage>().is_some() {
            BAD_INPUT
        } else {
            FAILURE
        }
    }
    /// The recorder saw the run end complete but its bag lacks some vehicle's step
    /// (named in its last `error:` line): the bag is not the run.
    pub const INCOMPLETE: u8 = 7;
}

/// A usage error: what the command line or the environment names is wrong (the message
/// names the flag or variable and the fix). A node exits [`exit::BAD_INPUT`] for it.
#[derive(Debug)]
pub struct Usage(pub String);

impl std::fmt::Display for Usage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Usage {}

/// Loads the scenario or says which file and key is wrong.
pub fn load_scenario(path: &std::path::Path) -> anyhow::Result<formation::scenario::Scenario> {
    formation::files::load_scenario(path).map_err(|e| anyhow::anyhow!("{e}"))
}

/// The longest wait any time flag accepts: a week. Longer is surely a typo, and
/// `Duration::from_secs_f64` panics past ~5.8e11 years.
pub const MAX_SECONDS: f64 = 7.0 * 24.0 * 3600.0;

/// A time flag in seconds, checked: finite, > 0 and at most [`MAX_SECONDS`].
pub fn seconds(flag: &str, value: f64) -> Result<std::time::Duration, String> {
    if !(value > 0.0 && value <= MAX_SECONDS) {
        return Err(format!("{flag} {value} is not a time: give seconds > 0 and at most {MAX_SECONDS} (a week)"));
    }
    Ok(std::time::Duration::from_secs_f64(value))
}

/// Percentile (0..=100) of a sample, nearest rank; 0 for an empty one.
pub fn percentile(sorted: &[u32], p: f64) -> u32 {
    if sorted.is_empty() {
        return 0;
    }
    let rank = ((p / 100.0) * (sorted.len() - 1) as f64).round() as usize;
    sorted[rank.min(sorted.len() - 1)]
}

/// CPU time (user + system, s) this process used so far, all threads (Linux; 0 elsewhere).
pub fn cpu_seconds() -> f64 {
    // Fields 14 and 15 of /proc/self/stat, in clock ticks (USER_HZ = 100 on Linux).
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else { return 0.0 };
    let Some(after) = stat.rfind(')').map(|i| &stat[i + 2..]) else { return 0.0 };
    let f: Vec<&str> = after.split_whitespace().collect();
    let tick = |i: usize| f.get(i).and_then(|x| x.parse::<f64>().ok()).unwrap_or(0.0);
    (tick(11) + tick(12)) / 100.0
}
