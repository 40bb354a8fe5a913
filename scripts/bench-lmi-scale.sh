#!/usr/bin/env bash
# How the certificate's cost grows with the formation (docs/certification.md §14): one
# Markov certify (paper gains, h_d = 0.85 s, r = 0.8, links round-robin over 4 modes) per
# process, so each line's peak memory is its own. The full LMI (the previous formulation)
# beside the cascade in the same run: N = 4 and 8 (BENCH_FULL_16=1 adds 16: > 13 min,
# ~3 GB). Release build.
# Usage: scripts/bench-lmi-scale.sh [REPEATS]   (default 3; the median is what to quote)
set -euo pipefail
cd "$(dirname "$0")/.."
reps="${1:-3}"
cargo build --release --quiet -p formation-certify --example scale
bin=target/release/examples/scale
run() { for _ in $(seq "$reps"); do "$bin" "$@"; done; }
echo "== previous formulation: the full LMI"
run 4 tdma full
"$bin" 8 chain full
[[ "${BENCH_FULL_16:-0}" == 1 ]] && "$bin" 16 tree full
echo "== cascade"
run 4 tdma cascade
run 8 chain cascade
run 16 tree cascade
run 64 tree cascade
run 64 chain cascade
"$bin" 256 tree cascade
echo "== fixed union phase (after switching_ends), cascade"
run 64 tree cascade union
