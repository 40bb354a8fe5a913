//! Bounds on the scenario values that size a run's memory or time. Each bound is stated,
//! with its reason, in docs/model.md ("Scenario limits"); the parser names the key that
//! breaks one. Every program (the in-process run, the nodes, the certificate) reads its
//! scenario through [`super::parse_scenario`], so none of them meets an unbounded value.

/// Control steps of a run (`run.duration / run.control_period`).
pub const MAX_STEPS: u64 = 100_000_000;
/// RK4 substeps per control step (`run.control_period / run.integration_step`).
pub const MAX_SUBSTEPS: u64 = 1_000;
/// Followers N.
pub const MAX_FOLLOWERS: usize = 1_024;
/// Packets held in all histories of a run together: each history keeps the largest
/// lag ⌈τ_max / T⌉ or the acceleration playout K, + 2 (136 B a packet).
pub const MAX_HISTORY_PACKETS: u64 = 2_000_000;
/// Rows the run keeps in memory and writes as CSV (recorded steps × vehicles).
pub const MAX_RECORDED_ROWS: u64 = 4_000_000;
/// Work of one run of one controller in [`super::run_work`] units (one unit ≈ one RK4
/// substep of one vehicle).
pub const MAX_WORK: u64 = 10_000_000_000;
/// Links a receiver scans per step that cost as much as one RK4 substep.
pub const LINK_SCANS_PER_UNIT: u64 = 128;
/// Topology modes (Λ is modes × modes).
pub const MAX_MODES: usize = 1_024;
/// Links of all modes together (the union is built by comparing them pairwise).
pub const MAX_LINKS: usize = 16_384;
/// Links into one receiver in one mode: the per-step `heard` count is one byte.
pub const MAX_IN_DEGREE: usize = 255;
/// Expected Markov switches before `topology.switching_ends` (the largest exit rate
/// times the switching time): the schedule keeps each one.
pub const MAX_EXPECTED_SWITCHES: f64 = 10_000_000.0;
