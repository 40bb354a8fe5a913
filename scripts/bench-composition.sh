#!/usr/bin/env bash
# Composition (docs/distributed.md, "Many vehicles in one process"): the lockstep's wall
# time with one process per vehicle (formation.sh's default) beside all followers in one
# auv-node --ids process (--followers-per-process N), on tree-16 and on the paper
# scenario, each pair in the same run of this script, and their ratio. The lockstep time
# is the channel's "run complete: … in X s wall" (step 0 to the END: start-up,
# discovery and certification excluded). Release build; insecure, unrecorded,
# uncertified (what is measured is the lockstep, not the keystore, bag or LMI).
# Usage: scripts/bench-composition.sh [TREE_SECONDS] [PAPER_SECONDS]
#        (simulated seconds of each run; default 200 and 1000, i.e. 4000 and 20000 steps)
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
tree_s=${1:-200}
paper_s=${2:-1000}
cargo build --release --quiet -p formation-nodes --bin auv-node --bin acoustic-channel
out="$root/target/bench-composition"
rm -rf "$out"
mkdir -p "$out"
# Each run on its own domain, away from the tests' (100..227) and the default 0.
domain=$((228 + ($$ % 4)))

# scenario NAME SECONDS → a copy shortened to SECONDS (switching for the first 2/3).
shortened() {
    local f="$out/$1-$2.toml"
    sed -e "s|^vehicle = .*|vehicle = \"$root/scenarios/vehicles/paper-auv.toml\"|" \
        -e "s|^duration = .*|duration = $2|" \
        -e "s|^switching_ends = .*|switching_ends = $(awk -v d="$2" 'BEGIN { printf "%.1f", d * 2 / 3 }')|" \
        -e "s|^steady_state_window = .*|steady_state_window = $(awk -v d="$2" 'BEGIN { printf "%.1f", d / 5 }')|" \
        "scenarios/$1.toml" >"$f"
    echo "$f"
}
# lockstep SCENARIO PER_PROCESS → the channel's lockstep wall time (s)
lockstep() {
    local dir="$out/$(basename "$1" .toml)-k$2"
    launch-scripts/formation.sh --insecure --no-record --allow-uncertified --domain "$domain" \
        --followers-per-process "$2" --run-dir "$dir" "$1" >"$dir.txt" 2>&1 ||
        { echo "error: the run failed, see $dir.txt and $dir/*.log" >&2; exit 1; }
    grep -h '^acoustic-channel: run complete' "$dir/acoustic-channel.log" |
        sed -E 's/.* steps in ([0-9.]+) s wall.*/\1/'
}
echo "machine: $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg)"
for case in "tree-16 $tree_s 16" "paper $paper_s 4"; do
    read -r name seconds followers <<<"$case"
    s=$(shortened "$name" "$seconds")
    steps=$(awk -v d="$seconds" 'BEGIN { printf "%d", d / 0.05 }')
    one=$(lockstep "$s" 1)
    composed=$(lockstep "$s" "$followers")
    awk -v n="$name" -v f="$followers" -v st="$steps" -v a="$one" -v b="$composed" 'BEGIN {
        printf "%s (%d followers, %d steps): one process per vehicle %.2f s (%.0f µs/step), %d followers in one process %.2f s (%.0f µs/step); ratio %.2f\n",
            n, f, st, a, a * 1e6 / st, f, b, b * 1e6 / st, a / b }'
done
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
