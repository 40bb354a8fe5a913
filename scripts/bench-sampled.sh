#!/usr/bin/env bash
# The sampled modem channel's exact verdict (docs/certification.md §18): the time of one
# verdict for N = 4 and N = 16, the spectral radius against the frame loss rate for the
# shipped gains (CSV + SVG under docs/figures/sampled/), and the nonlinear campaign of a
# lossy TDMA scenario on SEEDS seeds (default 200) for gains on both sides of ρ = 1.
# Release build. Usage: scripts/bench-sampled.sh [SEEDS]
set -euo pipefail
cd "$(dirname "$0")/.."
seeds="${1:-200}"
cargo build --release --quiet -p formation-certify --example sampled
bin=target/release/examples/sampled
mkdir -p docs/figures/sampled
echo "== one verdict"
"$bin" time
echo "== radius against loss (shipped gains, TDMA)"
"$bin" sweep docs/figures/sampled/radius_vs_loss.csv docs/figures/sampled/radius_vs_loss.svg
echo "== nonlinear campaign, $seeds seeds"
"$bin" campaign "$seeds"
