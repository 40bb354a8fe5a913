#!/usr/bin/env bash
# The project's test command (README, .ci/run): sets up what is missing, checks the vendored
# RustDDS against its release and patches, runs every Rust test of the workspace in one
# debug build, then the rclpy harness against the real processes of that same build
# (tests/python, BIN_DIR=target/debug).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# vendor/rustdds is RustDDS 0.15.1 + vendor/patches/rustdds, byte for byte (under a second).
bash scripts/check-vendor.sh
cargo test --workspace --locked
cargo build --workspace --bins --locked
env_sh=$(bash scripts/setup-python.sh | tail -n 1)
set +u  # the colcon and venv set-up scripts read unset variables
source "${env_sh#source }"
set -u
BIN_DIR="$PWD/target/debug" python -m pytest tests/python -v -p no:cacheprovider
