#!/usr/bin/env bash
# Benchmark of the LMI certificate (docs/certification.md §12):
#   1. `cargo bench -p formation-certify` (release): certify, max-delay, ranges on the
#      TDMA Markov set, and export of the system matrices;
#   2. the same SDP in CVXPY + Clarabel (venv under target/bench-venv);
#   3. the ratio CVXPY total / Rust certify.
# Usage: scripts/bench-lmi.sh [--quick]   (--quick: skip ranges, one repetition)
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
out="$root/target/bench-lmi"
mkdir -p "$out"
export BENCH_EXPORT="$out/system.json"
[[ "${1:-}" == "--quick" ]] && export BENCH_QUICK=1

echo "== Rust (release, cargo bench)"
cargo bench -p formation-certify --bench lmi 2>/dev/null | tee "$out/rust.txt"

venv="$root/target/bench-venv"
if [[ ! -x "$venv/bin/python" ]]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet cvxpy clarabel numpy
fi
echo "== CVXPY + Clarabel"
"$venv/bin/python" "$root/scripts/bench_lmi_cvxpy.py" "$BENCH_EXPORT" ${BENCH_QUICK:+1} | tee "$out/cvxpy.txt"

rust=$(awk '/^bench certify_markov_tdma_s/ {print $3}' "$out/rust.txt")
for label in default faer; do
  py=$(awk -v l="$label" '$1=="cvxpy" && $2==l {print $4}' "$out/cvxpy.txt")
  if [[ -n "$py" ]]; then
    awk -v a="$py" -v b="$rust" -v l="$label" 'BEGIN {printf "ratio cvxpy(%s)/rust certify = %.2f (%.3f s / %.3f s)\n", l, a / b, a, b}'
  fi
done | tee "$out/ratio.txt"
