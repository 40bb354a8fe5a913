#!/usr/bin/env bash
# The Bessel–Legendre hierarchy beside today's forms, same run (docs/certification.md §17):
# N = 4 (TDMA set, paper gains), fixed union. One `lmi-tool certify` per line (median of
# REPEATS processes' in-process wall time), then the largest certified delay of each form
# and order at r = 0 (constant delay and τ̇ ≤ 0) and r = 0.8, beside the exact margin.
# Release build.
# Usage: scripts/bench-legendre.sh [REPEATS] [MAX_ORDER]   (defaults 5 and 3)
set -euo pipefail
cd "$(dirname "$0")/.."
reps="${1:-5}"
max_order="${2:-3}"
cargo build --release --quiet -p formation-certify --bin lmi-tool
bin=target/release/lmi-tool
common=(--set tdma --variant fixed-union)
median() { sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'; }
wall() { # median wall time (s) of REPEATS certify processes
  for _ in $(seq "$reps"); do
    "$bin" certify "${common[@]}" "$@" --json | python3 -c 'import json,sys; print(json.load(sys.stdin)["wall_time"])'
  done | median
}
size() { "$bin" certify "${common[@]}" "$@" --json | python3 -c 'import json,sys; d=json.load(sys.stdin); print(d["size"][0], "unknowns, Φ", d["size"][1])'; }
maxd() { "$bin" max-delay "${common[@]}" --resolution 0.005 "$@" --json | python3 -c 'import json,sys; d=json.load(sys.stdin); print(d["max_delay"]["h_d"], "s in", round(d["seconds"],2), "s,", d["max_delay"]["solves"], "solves")'; }
"$bin" exact-margin --set tdma
echo "== one certify at h_d = 1.0 s (median of $reps processes, in-process wall time, s)"
for r in 0 0.8; do
  echo "-- r = $r"
  printf 'jensen                 %s s, %s\n' "$(wall --h-d 1.0 --r $r --form jensen)" "$(size --h-d 1.0 --r $r --form jensen)"
  printf 'rc                     %s s, %s\n' "$(wall --h-d 1.0 --r $r --form rc)" "$(size --h-d 1.0 --r $r --form rc)"
  for k in $(seq 0 "$max_order"); do
    printf 'legendre %s varying     %s s, %s\n' "$k" "$(wall --h-d 1.0 --r $r --order "$k")" "$(size --h-d 1.0 --r $r --order "$k")"
  done
done
for k in $(seq 0 "$max_order"); do
  printf 'legendre %s constant    %s s, %s\n' "$k" "$(wall --h-d 1.0 --order "$k" --constant-delay)" "$(size --h-d 1.0 --order "$k" --constant-delay)"
done
echo "== largest certified delay (resolution 0.005 s)"
for r in 0 0.8; do
  echo "-- r = $r"
  printf 'jensen                 %s\n' "$(maxd --r $r --form jensen)"
  printf 'rc                     %s\n' "$(maxd --r $r --form rc)"
  for k in $(seq 0 "$max_order"); do
    printf 'legendre %s varying     %s\n' "$k" "$(maxd --r $r --order "$k")"
  done
done
echo "-- constant delay τ ≡ h"
for k in $(seq 0 "$max_order"); do
  printf 'legendre %s constant    %s\n' "$k" "$(maxd --order "$k" --constant-delay)"
done
