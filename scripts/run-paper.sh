#!/usr/bin/env bash
# Sets up and runs the paper's scenario (both controllers, same seed) and prints the
# summary. Output: runs/paper/ (CSV time series per vehicle and controller, summary).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo build --release --locked --bin formation-sim --bin formation-figures
./target/release/formation-sim run scenarios/paper.toml --out runs/paper "$@"
./target/release/formation-figures runs/paper
