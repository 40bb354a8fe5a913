#!/usr/bin/env bash
# Campaign speed (docs/campaigns.md, "Speed"): RUNS seeded runs of the paper scenario
# (1000 s each) with `formation-sim campaign` on every core, against the single-run
# in-process time measured in the same bench (`cargo bench --bench campaign_single`):
# runs/s per core and the campaign machinery's overhead. Release build.
# Usage: scripts/bench-campaign.sh [RUNS]   (default 1000)
set -euo pipefail
cd "$(dirname "$0")/.."
runs="${1:-1000}"
threads=$(nproc)
cargo build --release --quiet --bin formation-sim
out=target/bench-campaign
rm -rf "$out"; mkdir -p "$out"
cat > "$out/seeds.toml" <<TOML
name = "bench-seeds"
scenario = "$PWD/scenarios/paper.toml"
[vary]
"run.seed" = { range = [1, $runs] }
TOML
single=$(cargo bench --quiet --bench campaign_single 2>/dev/null | tee /dev/stderr | sed -n 's/.*median \([0-9.]*\) s.*/\1/p')
start=$(date +%s.%N)
target/release/formation-sim campaign "$out/seeds.toml" --out "$out" --threads "$threads" 2> "$out/stderr.txt" > "$out/summary.txt"
end=$(date +%s.%N)
cat "$out/stderr.txt"
python3 - "$start" "$end" "$runs" "$threads" "$single" <<'PY'
import sys
start, end, runs, threads, single = float(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), float(sys.argv[5])
wall = end - start
per_core = runs / wall / threads
print(f"campaign: {runs} runs in {wall:.1f} s wall on {threads} threads (target < 60 s for 1000)")
print(f"runs/s per core {per_core:.2f}; single run {single:.4f} s = {1/single:.2f} runs/s")
print(f"campaign cost per run and core / single run = {wall * threads / runs / single:.3f} (overhead target < 1.10)")
PY
