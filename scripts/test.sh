#!/usr/bin/env bash
# The project's test command (README, .ci/run): sets up what is missing, then runs
# every Rust test of the workspace in one build.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo test --workspace --locked
