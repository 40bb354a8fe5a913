#!/usr/bin/env bash
# Complete bags at any load (issue 23; docs/distributed.md, "Recording"):
#  1. the cost of recording: PAIRS alternating pairs of the paper scenario (shortened to
#     SECONDS of simulated time), secured, `--no-record` against recorded (the recorder a
#     lockstep participant: the run waits for it), as µs a step of the lockstep (the
#     channel's "run complete: N steps in X s wall", step 0 to the END) and their ratio;
#  2. the heavy case: a recorded secured run with HOGS CPU hogs (`yes > /dev/null`)
#     beside it and the recorder started 12 s late on purpose: formation.sh exits 0,
#     the recorder says every step of every vehicle is in the bag, and the bag's export
#     equals the in-process run (scripts/check-export.py).
# Usage: scripts/bench-bags.sh [SECONDS] [PAIRS] [HOGS]   (default 1000, 3, 4)
# Environment: BIN_DIR (default target/release, built here).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
seconds=${1:-1000} pairs=${2:-3} hogs=${3:-4}
if [[ -z ${BIN_DIR:-} ]]; then
    cargo build --release --quiet --bins
    export BIN_DIR=$root/target/release
fi
out="$root/target/bench-bags"
rm -rf "$out"
mkdir -p "$out"
domain=$((232 - ($$ % 4)))
scenario="$out/paper-$seconds.toml"
sed -e "s|^vehicle = .*|vehicle = \"$root/scenarios/vehicles/paper-auv.toml\"|" \
    -e "s|^duration = .*|duration = $seconds|" \
    -e "s|^switching_ends = .*|switching_ends = $(awk -v d="$seconds" 'BEGIN { printf "%.1f", d * 2 / 3 }')|" \
    -e "s|^steady_state_window = .*|steady_state_window = $(awk -v d="$seconds" 'BEGIN { printf "%.1f", d / 5 }')|" \
    scenarios/paper.toml >"$scenario"
steps=$(awk -v d="$seconds" 'BEGIN { printf "%d", d / 0.05 + 0.5 }')

# run NAME FLAGS... → µs a step of the lockstep
run() {
    local name=$1 dir="$out/$1"
    shift
    launch-scripts/formation.sh --domain "$domain" --run-dir "$dir" "$@" "$scenario" >"$dir.txt" 2>&1 ||
        { echo "error: run $name failed, see $dir.txt and $dir/*.log" >&2; tail -n 20 "$dir.txt" >&2; exit 1; }
    grep -h '^acoustic-channel: run complete' "$dir/acoustic-channel.log" |
        sed -E 's/.* steps in ([0-9.]+) s wall.*/\1/' | awk -v n="$steps" '{ printf "%.0f", $1 * 1e6 / n }'
}

echo "bench-bags: paper scenario, $seconds s ($steps steps), secured; $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "1. recording cost, $pairs alternating pairs (µs a step of the lockstep):"
ratios=()
for ((k = 1; k <= pairs; k++)); do
    a=$(run "unrecorded-$k" --no-record)
    b=$(run "recorded-$k")
    grep -h 'every step of every vehicle is in the bag' "$out/recorded-$k/recorder.log" >/dev/null ||
        { echo "error: recorded-$k: the bag lacks a step" >&2; exit 1; }
    r=$(awk -v a="$a" -v b="$b" 'BEGIN { printf "%.2f", b / a }')
    ratios+=("$r")
    echo "   pair $k: --no-record $a µs, recorded $b µs: ${r}×"
done
echo "   recorded / unrecorded: ${ratios[*]}"

echo "2. recorded with $hogs CPU hogs beside it and the recorder 12 s late:"
bins="$out/bin"
mkdir -p "$bins"
for b in acoustic-channel lmi-tool-node auv-node formation-bag formation-sim; do ln -sf "$BIN_DIR/$b" "$bins/$b"; done
printf '#!/bin/sh\nsleep 12\nexec %q "$@"\n' "$BIN_DIR/formation-recorder" >"$bins/formation-recorder"
chmod +x "$bins/formation-recorder"
hog_pids=()
for ((k = 0; k < hogs; k++)); do
    yes >/dev/null &
    hog_pids+=($!)
done
stop_hogs() { for p in "${hog_pids[@]}"; do kill "$p" 2>/dev/null || true; done; }
trap stop_hogs EXIT
load=$(cut -d' ' -f1 /proc/loadavg)
us=$(BIN_DIR=$bins run loaded)
stop_hogs
echo "   $us µs a step (load at the start $load)"
grep -h 'done:' "$out/loaded/recorder.log" | sed 's/^/   /'
grep -h 'every step of every vehicle is in the bag' "$out/loaded/recorder.log" >/dev/null ||
    { echo "error: the loaded run's bag lacks a step" >&2; exit 1; }
"$BIN_DIR/formation-bag" export "$out/loaded/bag" --scenario "$scenario" --out "$out/exported" | sed 's/^/   /'
"$BIN_DIR/formation-sim" run "$scenario" --out "$out/in-process" >/dev/null
printf '   '
python3 scripts/check-export.py "$out/exported/pd" "$out/in-process/pd" 5
