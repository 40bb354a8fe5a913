#!/usr/bin/env bash
# Benchmark of the LMI certificate (docs/certification.md §11):
#   1. `cargo bench -p formation-certify` (release): certify, max-delay, ranges on the
#      TDMA Markov set, and export of the system matrices;
#   2. the same SDP in CVXPY + Clarabel (venv under target/bench-venv): the export carries the
#      LMI form and the symmetry tying of the unknowns, so CVXPY builds the identical SDP;
#   (BENCH_RC_MAX_DELAY=1: also max-delay with the previous formulation, slow)
#   3. the ratio CVXPY total / Rust certify.
# Usage: scripts/bench-lmi.sh [--quick]   (--quick: skip ranges, one certify repetition in cargo bench)
#        BENCH_ROUNDS=N: interleaved Rust/CVXPY rounds (default 5)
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
cargo build --release --quiet -p formation-certify --bin lmi-tool
tool="$(cargo metadata --format-version 1 --no-deps | "$venv/bin/python" -c 'import json,sys; print(json.load(sys.stdin)["target_directory"])')/release/lmi-tool"

# Interleave Rust and CVXPY runs so both see the same machine load.
rounds="${BENCH_ROUNDS:-5}"
echo "== interleaved: lmi-tool certify (Rust) vs CVXPY + Clarabel, $rounds rounds"
: > "$out/cvxpy.txt"; : > "$out/rust_certify.txt"
for round in $(seq "$rounds"); do
  "$tool" certify --set tdma --json | "$venv/bin/python" -c 'import json,sys; c=json.load(sys.stdin); print(c["wall_time"], c["solve_time"], c["margin"])' >> "$out/rust_certify.txt"
  "$venv/bin/python" "$root/scripts/bench_lmi_cvxpy.py" "$BENCH_EXPORT" 1 >> "$out/cvxpy.txt"
done
cat "$out/cvxpy.txt"
"$venv/bin/python" - "$out/rust_certify.txt" "$out/cvxpy.txt" <<'PY' | tee "$out/ratio.txt"
import statistics, sys
rust = [float(l.split()[0]) for l in open(sys.argv[1]) if l.strip()]
print(f"rust certify wall_s per round: {' '.join(f'{x:.3f}' for x in rust)} (median {statistics.median(rust):.3f})")
for label in ("default", "faer", "faer-lean", "direct", "direct-lean"):
    py = [float(l.split()[3]) for l in open(sys.argv[2]) if l.split()[:2] == ["cvxpy", label]]
    if py:
        print(f"cvxpy({label}) total_s per round: {' '.join(f'{x:.3f}' for x in py)}; "
              f"ratio of medians cvxpy/rust = {statistics.median(py) / statistics.median(rust):.2f}")
PY
