#!/usr/bin/env bash
# The lockstep floor over Zenoh beside the same floor over DDS (issue 13's Zenoh
# question), same process layouts, same run: `lockstep-floor` (DDS, RustDDS) and
# `tools/zenoh-floor` (ros2-client's Zenoh backend, peers on loopback TCP, no router).
# Builds both (release; the Zenoh tool in its own target dir, ~18 min the first time on
# 2 cores: zenoh is ~200 crates). Prints one markdown table. Not part of the tests.
# usage: scripts/bench-zenoh-floor.sh [--hosts] [STEPS]   (default 4000)
#   --hosts  also across two network-namespace hosts (launch-scripts/netns-hosts.sh, root):
#            the hub on one, one echo process hosting every vehicle on the other
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
across=0
if [[ ${1:-} == --hosts ]]; then across=1 && shift; fi
steps=${1:-4000}
[[ $steps =~ ^[1-9][0-9]*$ ]] || { echo "error: STEPS must be a whole number ≥ 1, got '$steps'" >&2; exit 2; }
export ROS_DISTRO=kilted ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-219}
cargo build --release -p formation-nodes --bin lockstep-floor --locked >&2
ztarget=${ZENOH_TARGET_DIR:-$PWD/target/zenoh-floor}
(cd tools/zenoh-floor && CARGO_TARGET_DIR=$ztarget cargo build --release >&2)
dds=target/release/lockstep-floor zen=$ztarget/release/zenoh-floor
pids=()
hub_on=() echo_on=()  # command prefixes: nothing on this host, `ip netns exec …` across hosts
export NETNS_PREFIX=zfloor
cleanup() {
    for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
    ((!across)) || launch-scripts/netns-hosts.sh down >/dev/null 2>&1 || true
}
trap cleanup EXIT
per_step() { sed -n 's/.*(\([0-9]*\) µs\/step.*/\1/p' | tail -n 1; }
run_dds() { # vehicles, groups (e.g. "0-4" or "0 1 2 3 4")
    local v=$1 g
    pids=()
    for g in $2; do "${echo_on[@]}" "$dds" echo --ids "$g" >/dev/null 2>&1 & pids+=($!); done
    timeout 600 "${hub_on[@]}" "$dds" hub --vehicles "$v" --steps "$steps" 2>/dev/null | per_step
    wait "${pids[@]}" 2>/dev/null || true
}
run_zenoh() { # vehicles, groups as FIRST-LAST
    local v=$1 g port=$((17400 + RANDOM % 500))
    pids=()
    for g in $2; do "${echo_on[@]}" "$zen" echo "${g%-*}" "${g#*-}" "$port" >/dev/null 2>&1 & pids+=($!); done
    timeout 600 "${hub_on[@]}" "$zen" hub "$v" "$steps" "$port" 2>/dev/null | per_step
    wait "${pids[@]}" 2>/dev/null || true
}
each() { local v=$1 out="" i; for ((i = 0; i < v; i++)); do out+="$i-$i "; done; echo "$out"; }
echo "| followers | layout (echo processes) | DDS floor µs/step | Zenoh floor µs/step | Zenoh ÷ DDS |"
echo "| --- | --- | --- | --- | --- |"
for n in 4 16 64; do
    v=$((n + 1))
    layouts=("all in one process|0-$n")
    ((n > 16)) || layouts+=("one process per vehicle|$(each "$v")")
    for l in "${layouts[@]}"; do
        name=${l%%|*} groups=${l#*|}
        d=$(run_dds "$v" "$groups") z=$(run_zenoh "$v" "$groups")
        ratio=$(awk -v z="$z" -v d="$d" 'BEGIN { printf "%.2f", z / d }')
        echo "| $n | $name ($(wc -w <<<"$groups")) | $d | $z | $ratio |"
    done
done
if ((across)); then
    launch-scripts/netns-hosts.sh up 2 >&2
    hub_on=(ip netns exec zfloor-0) echo_on=(ip netns exec zfloor-1)
    export ZENOH_FLOOR_HUB=10.77.0.1
    for n in 4 16 64; do
        v=$((n + 1))
        d=$(run_dds "$v" "0-$n") z=$(run_zenoh "$v" "0-$n")
        ratio=$(awk -v z="$z" -v d="$d" 'BEGIN { printf "%.2f", z / d }')
        echo "| $n | across two namespace hosts: hub on one, all vehicles in one process on the other (1) | $d | $z | $ratio |"
    done
fi
