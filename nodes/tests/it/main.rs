//! The nodes' integration tests, one module per area, in one test binary: each binary links
//! DDS and OpenSSL, so one binary instead of eleven saves most of the link time of
//! `cargo test` (the test command's wall time). Add a test to the module of its area, or a new
//! module here; a new file directly under `nodes/tests/` would be a binary of its own.
#![cfg(unix)]

mod support;

mod bags;
mod cli;
mod composition;
mod distributed;
mod forged_gains;
mod fuzz_replay;
mod hosts;
mod launcher;
mod live;
mod msgs;
mod protocol;
mod security;
