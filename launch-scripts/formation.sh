#!/usr/bin/env bash
# Runs a whole distributed formation: lmi-tool, acoustic channel, leader and every
# follower, each its own process, one log per node in the run folder; waits for the
# run, prints a summary, and stops every node it started on exit or Ctrl-C.
#
# usage: formation.sh [options] [scenario.toml]
#   --run-dir DIR        run folder (default runs/distributed-<date>)
#   --domain D           ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID, else 0)
#   --controller pd|baseline
#   --rate X             pace at X× real time (default: as fast as possible)
#   --timeout S          seconds before a missing node is reported (default 30)
#   --allow-uncertified  followers move without an LMI certificate (no lmi-tool started)
#   --no-record          do not record; by default every topic is recorded into the
#                        rosbag2 bag (MCAP) <run-dir>/bag by formation-recorder
# Environment: BIN_DIR (default target/release; nothing is built here).
set -uo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"

run_dir="" controller=() rate=() timeout=(--timeout 30) uncertified=0 record=1
while [[ $# -gt 0 ]]; do
    case $1 in
        --run-dir) run_dir=$2; shift 2 ;;
        --domain) export ROS_DOMAIN_ID=$2; shift 2 ;;
        --controller) controller=(--controller "$2"); shift 2 ;;
        --rate) rate=(--rate "$2"); shift 2 ;;
        --timeout) timeout=(--timeout "$2"); shift 2 ;;
        --allow-uncertified) uncertified=1; shift ;;
        --no-record) record=0; shift ;;
        -h|--help) sed -n '2,16p' "$0"; exit 0 ;;
        -*) echo "unknown option $1 (see --help)" >&2; exit 2 ;;
        *) SCENARIO=$1; shift ;;
    esac
done
[[ -f $SCENARIO ]] || { echo "error: scenario $SCENARIO not found" >&2; exit 2; }
for b in auv-node acoustic-channel; do need_bin "$b"; done
(( uncertified )) || need_bin lmi-tool-node
(( ! record )) || need_bin formation-recorder
run_dir=${run_dir:-$ROOT/runs/distributed-$(date +%Y%m%d-%H%M%S)}
mkdir -p "$run_dir"
n=$(followers_of "$SCENARIO")

declare -A pid_of=()
cleanup() {
    trap - EXIT INT TERM
    local left=()
    for name in "${!pid_of[@]}"; do
        kill -0 "${pid_of[$name]}" 2>/dev/null && left+=("${pid_of[$name]}")
    done
    if ((${#left[@]})); then
        kill -TERM "${left[@]}" 2>/dev/null
        for _ in $(seq 20); do
            local alive=0
            for p in "${left[@]}"; do kill -0 "$p" 2>/dev/null && alive=1; done
            ((alive)) || break
            sleep 0.1
        done
        kill -KILL "${left[@]}" 2>/dev/null
    fi
    wait 2>/dev/null
}
trap cleanup EXIT
trap 'echo "interrupted: stopping all nodes" >&2; exit 130' INT TERM

start() { # name, command…
    local name=$1; shift
    "$@" >"$run_dir/$name.log" 2>&1 &
    pid_of[$name]=$!
}

echo "formation: scenario $SCENARIO, $n followers, domain $ROS_DOMAIN_ID, logs in $run_dir"
t0=$(date +%s.%N)
if (( record )); then
    # First, so that its subscriptions are matched before the run's step 0.
    [[ -e $run_dir/bag ]] && { echo "error: $run_dir/bag exists already (use another --run-dir)" >&2; exit 2; }
    start recorder "$BIN_DIR/formation-recorder" --scenario "$SCENARIO" --out "$run_dir/bag"
    for _ in $(seq 100); do
        grep -q 'recording' "$run_dir/recorder.log" 2>/dev/null && break
        kill -0 "${pid_of[recorder]}" 2>/dev/null || break
        sleep 0.1
    done
fi
if (( ! uncertified )); then
    start lmi-tool "$BIN_DIR/lmi-tool-node" --scenario "$SCENARIO"
fi
start acoustic-channel "$BIN_DIR/acoustic-channel" --scenario "$SCENARIO" --run-dir "$run_dir" "${timeout[@]}" "${rate[@]}"
vehicle_args=(--scenario "$SCENARIO" --run-dir "$run_dir" "${timeout[@]}" "${controller[@]}")
(( uncertified )) && vehicle_args+=(--allow-uncertified)
start auv0 "$BIN_DIR/auv-node" --role leader --id 0 "${vehicle_args[@]}"
for i in $(seq 1 "$n"); do
    start "auv$i" "$BIN_DIR/auv-node" --role follower --id "$i" "${vehicle_args[@]}"
done

status=0
declare -A rc_of=()
for name in acoustic-channel auv0 $(for i in $(seq 1 "$n"); do echo "auv$i"; done); do
    wait "${pid_of[$name]}"; rc_of[$name]=$?
    (( rc_of[$name] != 0 )) && status=1
done
t1=$(date +%s.%N)
if (( record )); then
    # The recorder stops by itself once the last step's telemetry is in after the
    # channel's END (at most 60 s later); if the run failed it may not have seen an
    # END: ask it to finish the bag.
    for _ in $(seq 700); do kill -0 "${pid_of[recorder]}" 2>/dev/null || break; sleep 0.1; done
    kill -INT "${pid_of[recorder]}" 2>/dev/null
    wait "${pid_of[recorder]}"; rc_of[recorder]=$?
    (( rc_of[recorder] != 0 && status == 0 )) && status=1
fi

echo "formation: finished in $(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.2f", b - a }') s wall (including start-up and discovery)"
for name in acoustic-channel auv0 $(for i in $(seq 1 "$n"); do echo "auv$i"; done); do
    printf '  %-17s exit %s\n' "$name" "${rc_of[$name]}"
done
(( record )) && printf '  %-17s exit %s\n' recorder "${rc_of[recorder]}"
grep -h '^acoustic-channel:' "$run_dir/acoustic-channel.log" | sed 's/^/  /'
(( record )) && grep -h 'done:' "$run_dir/recorder.log" | sed 's/^/  /'
grep -h ': done:' "$run_dir"/auv*.log | sed 's/^/  /'
if (( status != 0 )); then
    echo "formation: FAILED; the nodes said:" >&2
    grep -h -i -E 'error|abort|no go|no packet|not certified|within' "$run_dir"/*.log | sed 's/^/  /' >&2
fi
exit $status
