//! The certificate's integration tests, one module per area, in one test binary (one link
//! instead of five). Add a test to the module of its area, or a new module here.
// Greek symbols of the paper as names (crate-level lints).
#![allow(confusable_idents, mixed_script_confusables)]

mod cascade;
mod certificate;
mod design;
mod legendre;
mod lmi_tool_cli;
mod lmi_tool_limits;
mod predictor;
mod sampled;
mod simulate;
