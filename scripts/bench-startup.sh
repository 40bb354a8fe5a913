#!/usr/bin/env bash
# Secured start-up, measured (issue 23: the default --startup-timeout should follow from
# it): RUNS starts of launch-scripts/formation.sh with one keystore (--keystore, made once)
# on the paper scenario shortened to 10 s, recorded as by default. Per start, the wall time
# from the launch to every follower's verified gains ("certified gains" in its log), to the
# channel's "lockstep started" (every vehicle's packet 0 in), and to the launcher's exit.
# Polls the logs every 50 ms. A table on stdout; the run folders in WORK (kept).
#
# usage: scripts/bench-startup.sh [RUNS (default 10)] [--insecure]
# Environment: BIN_DIR (default target/release), WORK (default a new temporary folder),
# DOMAIN_BASE (default 150: start k runs on domain DOMAIN_BASE + k).
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
runs=${1:-10}
mode=(--keystore)
[[ ${2:-} == --insecure ]] && mode=(--insecure)
export BIN_DIR=${BIN_DIR:-$ROOT/target/release}
work=${WORK:-$(mktemp -d /tmp/bench-startup.XXXXXX)}
base=${DOMAIN_BASE:-150}
mkdir -p "$work/scenario/vehicles"
cp "$ROOT/scenarios/vehicles/paper-auv.toml" "$work/scenario/vehicles/"
sed -e 's/^duration = 1000.0/duration = 10.0/' -e 's/^switching_ends = 800.0/switching_ends = 6.7/' \
    "$ROOT/scenarios/paper.toml" >"$work/scenario/paper-10s.toml"
scenario=$work/scenario/paper-10s.toml
followers=4
if [[ ${mode[0]} == --keystore ]]; then
    [[ -d $work/keystore ]] || "$ROOT/scripts/make-keystore.sh" "$work/keystore" --followers "$followers" >/dev/null
    mode=(--keystore "$work/keystore")
fi
now() { date +%s.%N; }
since() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.2f", b - a }'; }

echo "| start | gains verified (all $followers followers) | lockstep started | launcher exit | exit code |"
echo "| --- | --- | --- | --- | --- |"
for ((k = 1; k <= runs; k++)); do
    run=$work/run$k
    rm -rf "$run"
    t0=$(now)
    "$ROOT/launch-scripts/formation.sh" "${mode[@]}" --run-dir "$run" --domain $((base + k % 50)) "$scenario" \
        >"$work/launch$k.out" 2>"$work/launch$k.err" &
    pid=$!
    gains="" lock=""
    while kill -0 "$pid" 2>/dev/null; do
        if [[ -z $gains ]]; then
            got=$(cat "$run"/auv[1-9]*.log 2>/dev/null | grep -c 'certified gains α' || true)
            ((got >= followers)) && gains=$(since "$t0")
        fi
        if [[ -z $lock ]] && grep -q 'lockstep started' "$run/acoustic-channel.log" 2>/dev/null; then
            lock=$(since "$t0")
        fi
        sleep 0.05
    done
    rc=0
    wait "$pid" || rc=$?
    echo "| $k | ${gains:--} s | ${lock:--} s | $(since "$t0") s | $rc |"
done
echo
echo "run folders in $work"
