//! The certificate's integration tests, one module per area, in one test binary (one link
//! instead of five). Add a test to the module of its area, or a new module here.

mod cascade;
mod certificate;
mod lmi_tool_cli;
mod lmi_tool_limits;
mod sampled;
mod simulate;
