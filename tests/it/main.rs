//! The workspace's cross-crate integration tests (the command-line programs, campaigns,
//! figures, generated formations), one module per area, in one test binary so the build links
//! once. Add a test to the module of its area, or a new module here; a new file directly under
//! `tests/` would be a binary of its own.

mod common;

mod broken_pipe;
mod campaign;
mod campaign_figures;
mod figures;
mod generated_runs;
mod modem_channel;
mod paper_run;
mod scenario_errors;
mod scenario_generators;
mod sim_streaming;
