#!/usr/bin/env bash
# Runs a whole distributed formation: recorder, lmi-tool, acoustic channel, leader and
# every follower, each its own process, one log per node in the run folder; waits for
# the run, prints a summary, and stops every node it started on exit or Ctrl-C; killed
# with SIGKILL (no trap runs), its nodes end by themselves (--launcher-pid).
# It watches every node: when one exits with an error, or before the run is complete,
# it names it (ROS name, exit code or signal, last log line) and stops the others at
# once (the recorder with SIGINT so that it finishes the bag, the rest with SIGTERM,
# SIGKILL after 2 s).
#
# usage: formation.sh [options] [scenario.toml]
#   --run-dir DIR          run folder (default runs/distributed-<date>)
#   --domain D             ROS_DOMAIN_ID, 0..232 (default: $ROS_DOMAIN_ID, else 0)
#   --controller LAW       follower law (auv-node --list-laws: pd, baseline; default the
#                          first of the scenario's run.controllers)
#   --rate X               pace at X× real time, 0.001 ≤ X ≤ 1e6 (default: as fast as possible)
#   --timeout S            seconds before a missing node is reported (default 30)
#   --startup-timeout S    seconds the start-up (discovery, certification) may take (default 120)
#   --allow-uncertified    followers move without an LMI certificate (no lmi-tool started)
#   --no-record            do not record; by default every topic is recorded into the
#                          rosbag2 bag (MCAP) <run-dir>/bag by formation-recorder
#   --insecure             no DDS Security; by default the launcher makes a keystore in
#                          <run-dir>/keystore (scripts/make-keystore.sh, openssl) and
#                          every node runs secured with it (docs/security.md)
#   --only PARTS           start only these parts here, comma-separated from recorder,
#                          lmi-tool, channel, vehicles (default: all); for one host of a
#                          formation spread over several (docs/distributed.md, Across hosts)
#   --vehicles LIST        start only these vehicles here (ids and ranges: 0-2,4; with
#                          --only, in addition to its parts); the run ends here when they end
#   --keystore DIR         use this keystore (made once with scripts/make-keystore.sh and
#                          copied to every host) instead of making one per run
#   --followers-per-process K
#                          host K followers in each auv-node process (auv-node --ids,
#                          one DDS participant per process; default 1: one process per
#                          vehicle); K > 1 needs --insecure (one enclave per participant)
#   --batch                batched lockstep: the channel sends every go of a step in one
#                          message and each vehicle process its packets in one
#                          (docs/distributed.md "Fleet scale"); needs --insecure
#   --lockstep-qos Q       reliability of the lockstep topics, best-effort (default) or
#                          reliable, given to the channel, the vehicles and the recorder
#                          alike (docs/distributed.md "Lockstep QoS")
#   --live                 also start formation-live: the run in Foxglove (open connection
#                          ws://localhost:8765) and in a browser (http://localhost:8765/);
#                          it only reads telemetry, without DDS Security; started first
#                          (a port in use stops the launch), if it dies during the run
#                          the run goes on (docs/live.md)
#   --live-port P          its port, 1..65535 (implies --live; default 8765)
# Seconds are numbers > 0 and ≤ 86400. Exit: 0 run complete (and, recorded, every step
# of every vehicle in the bag), 1 a node failed or the bag lacks a step (the recorder's
# exit 7 names the vehicle and the steps), 2 bad arguments (nothing started), 130 interrupted.
# Environment: BIN_DIR (default target/release; nothing is built here).
set -uo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"

# ---- arguments: all checked before anything is started ----------------------------
usage_error() {
    echo "error: $*" >&2
    exit 2
}
# number_where VALUE CONDITION: VALUE is a decimal number x with CONDITION (awk: bash
# has no floating point; inf and nan are not numbers here).
number_where() {
    [[ $1 =~ ^[+-]?([0-9]+[.]?[0-9]*|[.][0-9]+)([eE][-+]?[0-9]+)?$ ]] &&
        awk -v x="$1" "BEGIN { x += 0; exit !($2) }"
}
seconds_arg() { # flag value
    number_where "$2" 'x > 0 && x <= 86400' || usage_error "$1 must be a number of seconds > 0 and ≤ 86400, got '$2'"
}

only="" only_vehicles="" keystore=""
run_dir="" controller=() rate=() timeouts=(--timeout 30) uncertified=0 record=1 insecure=0
scenario_given="" domain_from=ROS_DOMAIN_ID per_process=1 batch=() live=0 live_port=8765 lockstep_qos=()
declare -A value_of_flag=([--run-dir]="a folder" [--domain]="a DDS domain id 0..232"
    [--controller]="a follower law (auv-node --list-laws)" [--rate]="a number from 0.001 to 1e6"
    [--timeout]="seconds > 0" [--startup-timeout]="seconds > 0"
    [--followers-per-process]="a whole number of followers ≥ 1"
    [--only]="parts from recorder,lmi-tool,channel,vehicles" [--vehicles]="vehicle ids and ranges, e.g. 0-2,4"
    [--keystore]="a keystore folder" [--live-port]="a TCP port 1..65535"
    [--lockstep-qos]="best-effort or reliable")
while [[ $# -gt 0 ]]; do
    [[ $1 == --*=* ]] && set -- "${1%%=*}" "${1#*=}" "${@:2}"
    if [[ -n ${value_of_flag[$1]:-} ]] && [[ $# -lt 2 || $2 == --* ]]; then
        usage_error "$1 needs a value: ${value_of_flag[$1]} (see --help)"
    fi
    case $1 in
        --run-dir)
            [[ -n $2 ]] || usage_error "--run-dir needs a folder, got ''"
            run_dir=$2
            shift 2
            ;;
        --domain)
            export ROS_DOMAIN_ID=$2
            domain_from=--domain
            shift 2
            ;;
        --controller)
            # Checked against the laws auv-node knows once BIN_DIR is known (below).
            controller=(--controller "$2")
            shift 2
            ;;
        --rate)
            number_where "$2" 'x >= 0.001 && x <= 1e6' ||
                usage_error "--rate must be a number from 0.001 to 1e6 (× real time), got '$2'"
            rate=(--rate "$2")
            shift 2
            ;;
        --timeout)
            seconds_arg "$1" "$2"
            timeouts[1]=$2
            shift 2
            ;;
        --startup-timeout)
            seconds_arg "$1" "$2"
            timeouts+=(--startup-timeout "$2")
            shift 2
            ;;
        --allow-uncertified) uncertified=1 && shift ;;
        --no-record) record=0 && shift ;;
        --insecure) insecure=1 && shift ;;
        --batch) batch=(--batch) && shift ;;
        --lockstep-qos)
            [[ $2 == best-effort || $2 == reliable ]] ||
                usage_error "--lockstep-qos must be best-effort or reliable, got '$2'"
            lockstep_qos=(--lockstep-qos "$2")
            shift 2
            ;;
        --live) live=1 && shift ;;
        --live-port)
            [[ $2 =~ ^[1-9][0-9]{0,4}$ ]] && (($2 <= 65535)) || usage_error "--live-port must be a TCP port 1..65535, got '$2'"
            live=1 live_port=$2
            shift 2
            ;;
        --followers-per-process)
            [[ $2 =~ ^[1-9][0-9]{0,5}$ ]] ||
                usage_error "--followers-per-process must be a whole number of followers from 1 to 999999, got '$2'"
            per_process=$2
            shift 2
            ;;
        --only)
            [[ $2 =~ ^(recorder|lmi-tool|channel|vehicles)(,(recorder|lmi-tool|channel|vehicles))*$ ]] ||
                usage_error "--only takes parts from recorder,lmi-tool,channel,vehicles (comma-separated), got '$2'"
            only=$2
            shift 2
            ;;
        --vehicles)
            [[ $2 =~ ^[0-9]{1,6}(-[0-9]{1,6})?(,[0-9]{1,6}(-[0-9]{1,6})?)*$ ]] ||
                usage_error "--vehicles takes vehicle ids and ranges like 0-2,4, got '$2'"
            only_vehicles=$2
            shift 2
            ;;
        --keystore)
            [[ -f $2/public/ca.cert.pem ]] ||
                usage_error "--keystore $2 is not a keystore (no public/ca.cert.pem): make one with scripts/make-keystore.sh DIR --followers N"
            keystore=$2
            shift 2
            ;;
        -h | --help)
            awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "$0"
            exit 0
            ;;
        -*) usage_error "unknown option $1 (see --help)" ;;
        *)
            [[ -z $scenario_given ]] || usage_error "one scenario only, got '$scenario_given' and '$1'"
            SCENARIO=$1 scenario_given=$1
            shift
            ;;
    esac
done
[[ $ROS_DOMAIN_ID =~ ^[0-9]{1,3}$ ]] && ((10#$ROS_DOMAIN_ID <= 232)) ||
    usage_error "$domain_from must be a DDS domain id 0..232, got '$ROS_DOMAIN_ID'"
export ROS_DOMAIN_ID=$((10#$ROS_DOMAIN_ID))
[[ -f $SCENARIO && -r $SCENARIO ]] || usage_error "scenario $SCENARIO is not a readable file"
# A secured participant authenticates as one enclave, and the keystore has one per
# vehicle node, each allowed only its own topics (docs/distributed.md).
((per_process == 1 || insecure)) ||
    usage_error "--followers-per-process $per_process needs --insecure: DDS Security gives each process's participant one enclave, and the keystore has one per vehicle node"
((${#batch[@]} == 0 || insecure)) ||
    usage_error "--batch needs --insecure: the batch topics are shared by every vehicle, so DDS Security's per-topic permissions cannot tell the vehicles apart"
n=$(followers_of "$SCENARIO")
# The parts this launcher starts (--only, --vehicles); by default the whole formation.
declare -A part=() vehicle_here=()
if [[ -z $only && -z $only_vehicles ]]; then
    part=([recorder]=1 [lmi-tool]=1 [channel]=1 [vehicles]=1)
else
    for p in ${only//,/ }; do part[$p]=1; done
fi
if [[ -n $only_vehicles ]]; then
    [[ -z ${part[vehicles]:-} ]] || usage_error "--only vehicles starts every vehicle: give either it or --vehicles $only_vehicles"
    for r in ${only_vehicles//,/ }; do
        a=$((10#${r%-*})) b=$((10#${r#*-}))
        ((a <= b)) || usage_error "--vehicles range $r runs backwards (write $b-$a)"
        ((b <= n)) || usage_error "--vehicles $r: the scenario has vehicles 0..$n"
        for ((v = a; v <= b; v++)); do
            [[ -z ${vehicle_here[$v]:-} ]] || usage_error "--vehicles names vehicle $v twice"
            vehicle_here[$v]=1
        done
    done
elif [[ -n ${part[vehicles]:-} ]]; then
    for ((v = 0; v <= n; v++)); do vehicle_here[$v]=1; done
fi
[[ -n ${part[channel]:-} || ${#vehicle_here[@]} -gt 0 ]] ||
    usage_error "--only $only: the run here ends when its channel or vehicles end; add channel or vehicles, or start the recorder (record.sh) or the lmi-tool (lmi-tool.sh) by hand"
[[ -n ${part[recorder]:-} ]] || record=0
lmi_here=1
[[ -n ${part[lmi-tool]:-} ]] || lmi_here=0
((${#vehicle_here[@]} == 0)) || need_bin auv-node
if ((${#controller[@]})); then
    need_bin auv-node
    laws=$("$BIN_DIR/auv-node" --list-laws) || usage_error "$BIN_DIR/auv-node --list-laws failed"
    grep -qxF -- "${controller[1]}" <<<"$laws" ||
        usage_error "--controller must be one of $(paste -sd, <<<"$laws" | sed 's/,/, /g'), got '${controller[1]}'"
fi
[[ -z ${part[channel]:-} ]] || need_bin acoustic-channel
((uncertified || !lmi_here)) || need_bin lmi-tool-node
((!record)) || need_bin formation-recorder
((!live)) || need_bin formation-live
run_dir=${run_dir:-$ROOT/runs/distributed-$(date +%Y%m%d-%H%M%S)}
if ((record)) && [[ -e $run_dir/bag ]]; then
    usage_error "$run_dir/bag exists already (use another --run-dir)"
fi
mkdir -p "$run_dir" || usage_error "cannot create the run folder --run-dir $run_dir"
# DDS Security (docs/security.md): one keystore per run, every node gets its enclave.
security=()
if ((!insecure)) && [[ -n $keystore ]]; then
    security=(--keystore "$keystore")
elif ((!insecure)); then
    command -v openssl >/dev/null || usage_error "DDS Security needs the openssl command (apt-get install openssl), or pass --insecure"
    "$ROOT/scripts/make-keystore.sh" "$run_dir/keystore" --followers "$n" >"$run_dir/keystore.log" 2>&1 ||
        usage_error "cannot make the DDS Security keystore in $run_dir/keystore (see $run_dir/keystore.log), or pass --insecure"
    security=(--keystore "$run_dir/keystore")
fi
# Vehicle keys: auvN for a process of one vehicle, auvA-B for followers A..B together.
# Only the vehicles started here; a process hosts up to K consecutive followers.
vehicles=()
[[ -z ${vehicle_here[0]:-} ]] || vehicles+=(auv0)
for ((i = 1; i <= n; i++)); do
    [[ -n ${vehicle_here[$i]:-} ]] || continue
    last=$i
    while ((last + 1 <= n && last + 1 - i < per_process)) && [[ -n ${vehicle_here[$((last + 1))]:-} ]]; do ((last++)); done
    if ((last == i)); then vehicles+=("auv$i"); else vehicles+=("auv$i-$last"); fi
    i=$last
done
# Recorded with the channel here: the recorder takes part in the lockstep (the run waits
# until it has matched every topic, and never leads what it stored by more than a window),
# so it loses no sample at any load (docs/distributed.md, Recording).
recorder_lockstep=() channel_waits=()
if ((record)) && [[ -n ${part[channel]:-} ]]; then
    recorder_lockstep=(--lockstep) channel_waits=(--wait-for-recorder)
fi
# The nodes whose exit 0 ends the run here.
here=("${vehicles[@]}")
[[ -z ${part[channel]:-} ]] || here=(acoustic-channel "${here[@]}")

# ---- the nodes ----------------------------------------------------------------------
# Every node's command line is built here, and only here; NODE_ARGS (common.sh) go to
# every node.
# Every node ends with this launcher, kill -9 of it included (nodes/src/supervision.rs).
supervised=(--launcher-pid $$)
vehicle_args=(--scenario "$SCENARIO" --run-dir "$run_dir" "${timeouts[@]}" "${controller[@]}" "${batch[@]}" "${lockstep_qos[@]}")
((uncertified)) && vehicle_args+=(--allow-uncertified)
node_command() { # key → the array cmd
    case $1 in
        recorder) cmd=("$BIN_DIR/formation-recorder" --scenario "$SCENARIO" --out "$run_dir/bag" "${batch[@]}" "${lockstep_qos[@]}" "${recorder_lockstep[@]}") ;;
        lmi-tool) cmd=("$BIN_DIR/lmi-tool-node" --scenario "$SCENARIO") ;;
        # Reads plain-text telemetry only: no enclave needed (docs/security.md, docs/live.md).
        live)
            cmd=("$BIN_DIR/formation-live" --scenario "$SCENARIO" --port "$live_port" "${supervised[@]}" "${NODE_ARGS[@]}")
            return
            ;;
        acoustic-channel)
            cmd=("$BIN_DIR/acoustic-channel" --scenario "$SCENARIO" --run-dir "$run_dir" "${timeouts[@]}" "${rate[@]}" "${batch[@]}" "${lockstep_qos[@]}" "${channel_waits[@]}")
            ;;
        auv0) cmd=("$BIN_DIR/auv-node" --role leader --id 0 "${vehicle_args[@]}") ;;
        auv*-*) cmd=("$BIN_DIR/auv-node" --ids "${1#auv}" "${vehicle_args[@]}") ;;
        auv*) cmd=("$BIN_DIR/auv-node" --role follower --id "${1#auv}" "${vehicle_args[@]}") ;;
    esac
    cmd+=("${security[@]}" "${supervised[@]}" "${NODE_ARGS[@]}")
}
ros_name() {
    case $1 in
        recorder) echo /formation_recorder ;;
        lmi-tool) echo /lmi_tool ;;
        live) echo /formation_live ;;
        acoustic-channel) echo /acoustic_channel ;;
        auv*-*) # auvA-B
            local ids=${1#auv}
            echo "/auv${ids%-*}/auv_node … /auv${ids#*-}/auv_node (one process)"
            ;;
        *) echo "/$1/auv_node" ;;
    esac
}

# ---- supervision --------------------------------------------------------------------
exec 3>&2  # the launcher's own messages; fd 2 is muted in the polling loops (below)
declare -A pid_of=() rc_of=() exit_ms_of=() stopped=() early=()
started=()  # keys, in start order
failed=()   # keys of the nodes that failed, in the order noticed
complete=0  # the channel exited 0: it sent the END of the last step
stopping=0  # exits from here on were asked for
start() { # key
    local -a cmd
    node_command "$1"
    "${cmd[@]}" >"$run_dir/$1.log" 2>&1 </dev/null &
    pid_of[$1]=$!
    started+=("$1")
}
running() { [[ -n ${pid_of[$1]:-} && -z ${rc_of[$1]:-} ]]; }
# NOW_MS: wall clock in ms (no subshell, so that bash reaps the nodes in this process).
now_ms() {
    local us=${EPOCHREALTIME//[!0-9]/}
    NOW_MS=$((us / 1000))
}

# Whether a node's exit is a failure. The vehicles and the channel exit 0 only at the
# END of the run; the recorder exits 0 once it recorded the END (or when stopped or
# idle); the lmi-tool serves until it is stopped.
judge() { # key rc
    # The recorder's exit 7 (it saw the run end but its bag lacks some vehicle's step)
    # fails the run even when formation.sh asked it to finish: the bag is not the run.
    [[ $1 == recorder && $2 == 7 ]] && failed+=("$1") && return
    ((stopping)) && return
    case $1 in
        acoustic-channel) if (($2 == 0)); then complete=1; else failed+=("$1"); fi ;;
        auv*) (($2 == 0)) || failed+=("$1") ;;
        recorder)
            if (($2 != 0)); then
                failed+=("$1")
            elif ((!complete)) && ! grep -q 'done: the run ended' "$run_dir/recorder.log"; then
                failed+=("$1") && early[$1]=1
            fi
            ;;
        lmi-tool)
            if ((!complete)); then
                failed+=("$1")
                (($2 != 0)) || early[$1]=1
            fi
            ;;
        live)
            # Before the run (port in use): the launch stops. During it: a viewer of the
            # run is gone, the run goes on.
            if ((!run_started)); then
                failed+=("$1")
            elif ((!complete)); then
                echo "formation: warning: /formation_live ended during the run ($(describe "$2")); the run goes on without the live view" >&3
            fi
            ;;
    esac
}

# Reaps the nodes that exited since the last call: bash reaps its children as they
# exit, so a node whose pid is gone has exited, and `wait` gives its status.
poll_exits() {
    local key
    for key in "${started[@]}"; do
        running "$key" || continue
        kill -0 "${pid_of[$key]}" 2>/dev/null && continue
        wait "${pid_of[$key]}"
        rc_of[$key]=$?
        now_ms
        exit_ms_of[$key]=$NOW_MS
        judge "$key" "${rc_of[$key]}"
    done
}

# Polls every 0.2 s until the command `$@` holds (0) or a node failed (1). Called with
# 2>/dev/null: bash prints a "Killed" notice of its own for a job killed by a signal,
# the launcher says which node it was instead.
supervise_until() {
    while :; do
        poll_exits
        ((${#failed[@]})) && return 1
        "$@" && return 0
        sleep 0.2
    done
}

# Stops every node still running: SIGINT to the recorder (it finishes the bag; a
# background job ignores SIGINT until the recorder sets its handler, so SIGTERM follows
# after 1 s), SIGTERM to the others; SIGKILL after 2 s (the recorder: 5 s). Called with
# 2>/dev/null, as supervise_until.
stop_nodes() {
    stopping=1
    poll_exits
    local key since left
    for key in "${started[@]}"; do
        running "$key" || continue
        stopped[$key]=1
        if [[ $key == recorder ]]; then kill -INT "${pid_of[$key]}"; else kill -TERM "${pid_of[$key]}"; fi
    done
    now_ms
    since=$NOW_MS
    while :; do
        poll_exits
        left=()
        for key in "${started[@]}"; do running "$key" && left+=("$key"); done
        ((${#left[@]})) || return 0
        now_ms
        for key in "${left[@]}"; do
            if [[ $key == recorder ]]; then
                ((NOW_MS - since >= 5000)) && kill -KILL "${pid_of[$key]}"
                ((NOW_MS - since >= 1000)) && kill -TERM "${pid_of[$key]}"
            else
                ((NOW_MS - since >= 2000)) && kill -KILL "${pid_of[$key]}"
            fi
        done
        sleep 0.1
    done
}

cleanup() {
    trap '' INT TERM
    trap - EXIT
    stop_nodes 2>/dev/null
}
trap cleanup EXIT
trap 'echo "formation: interrupted: stopping all nodes" >&3; exit 130' INT TERM

describe() { # rc → words
    local rc=$1
    if ((rc > 128)); then
        echo "killed by signal SIG$(kill -l $((rc - 128))) ($((rc - 128)))"
        return
    fi
    case $rc in
        1) echo "exit 1 (middleware or file failure)" ;;
        2) echo "exit 2 (bad arguments or scenario)" ;;
        3) echo "exit 3 (aborted by the channel)" ;;
        4) echo "exit 4 (a peer did not answer)" ;;
        5) echo "exit 5 (gains not certified)" ;;
        6) echo "exit 6 (the bag could not be written to the end; if it has no summary: formation-bag reindex $run_dir/bag)" ;;
        7) echo "exit 7 (the bag lacks some vehicle's step, named in the recorder's error line: it is not the run)" ;;
        *) echo "exit $rc" ;;
    esac
}

# One line per failed node: ROS name, how it ended, when, its log's last line (and its
# last error line, if that is another one).
report_failures() {
    local key log last err
    for key in "${failed[@]}"; do
        log=$run_dir/$key.log
        printf 'formation: FAILED: %s %s%s after %s s of the run; log %s\n' "$(ros_name "$key")" \
            "$(describe "${rc_of[$key]}")" "${early[$key]:+ before the run was complete}" \
            "$(awk -v ms=$((exit_ms_of[$key] - t0_ms)) 'BEGIN { printf "%.1f", ms / 1000 }')" "$log"
        last=$(grep -v '^[[:space:]]*$' "$log" | tail -n 1)
        err=$(grep -i 'error' "$log" | tail -n 1)
        echo "  its last log line: ${last:-(none: the log is empty)}"
        [[ -n $err && $err != "$last" ]] && echo "  its last error line: $err"
    done >&3
}

recorder_ready() {
    ! running recorder || grep -q 'recording' "$run_dir/recorder.log" || {
        now_ms
        ((NOW_MS - t0_ms > 10000))
    }
}
run_finished() {
    local v
    for v in "${here[@]}"; do [[ ${rc_of[$v]:-} == 0 ]] || return 1; done
}
live_ready() {
    ! running live || grep -q 'serving' "$run_dir/live.log" || {
        now_ms
        ((NOW_MS - tl_ms > 10000)) &&
            echo "formation: warning: /formation_live is not serving after 10 s (see $run_dir/live.log); starting the run anyway" >&3
    }
}
recorder_finished() {
    ! running recorder || {
        now_ms
        ((NOW_MS - t1_ms > 70000))
    }
}

# ---- the run ------------------------------------------------------------------------
echo "formation: scenario $SCENARIO, $n followers$(((per_process > 1)) && echo " ($per_process per process)"), domain $ROS_DOMAIN_ID, $(((insecure)) && echo "INSECURE (no DDS Security)" || echo "secured (DDS Security, ${keystore:-$run_dir/keystore})"), logs in $run_dir"
[[ -z $only && -z $only_vehicles ]] || echo "formation: starting here only: ${only:+$only }${vehicles[*]}"
t0=$(date +%s.%N)
now_ms
t0_ms=$NOW_MS
ok=1 run_started=0
if ((record)); then
    # First, so that its subscriptions are matched before the run's step 0.
    start recorder
    supervise_until recorder_ready 2>/dev/null || ok=0
fi
if ((ok && live)); then
    # Before the run, so that a port in use stops the launch before anything moves.
    start live
    now_ms
    tl_ms=$NOW_MS
    supervise_until live_ready 2>/dev/null || ok=0
    ((ok)) && echo "formation: live view: Foxglove → open connection ws://localhost:$live_port; page → http://localhost:$live_port/"
fi
if ((ok)); then
    run_started=1
    ((uncertified || !lmi_here)) || start lmi-tool
    [[ -z ${part[channel]:-} ]] || start acoustic-channel
    for v in "${vehicles[@]}"; do start "$v"; done
    supervise_until run_finished 2>/dev/null || ok=0
fi
t1=$(date +%s.%N)
now_ms
t1_ms=$NOW_MS
if ((ok && record)); then
    # The recorder stops by itself once the last step's telemetry is in after the
    # channel's END (at most 60 s later); past 70 s stop_nodes asks it to finish.
    supervise_until recorder_finished 2>/dev/null || ok=0
fi
if ((!ok)); then
    report_failures
    others=()
    for key in "${started[@]}"; do running "$key" && others+=("$(ros_name "$key")"); done
    ((${#others[@]})) && echo "formation: stopping ${others[*]}" >&3
fi
stop_nodes 2>/dev/null
if ((ok)) && [[ ${rc_of[recorder]:-} == 7 ]]; then
    ok=0
    report_failures
fi

if ((ok)); then
    echo "formation: finished in $(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.2f", b - a }') s wall (including start-up and discovery)"
else
    echo "formation: stopped after $(awk -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN { printf "%.2f", b - a }') s wall"
fi
for key in acoustic-channel "${vehicles[@]}" recorder lmi-tool live; do
    [[ -n ${pid_of[$key]:-} ]] || continue
    if [[ $key == lmi-tool && -n ${stopped[$key]:-} ]] && ((ok)); then
        printf '  %-17s served the gains until the end\n' "$key"
    elif [[ $key == live && -n ${stopped[$key]:-} ]] && ((ok)); then
        printf '  %-17s served the live view until the end\n' "$key"
    elif [[ -n ${stopped[$key]:-} ]]; then
        printf '  %-17s stopped by formation.sh: %s\n' "$key" "$(describe "${rc_of[$key]}")"
    else
        printf '  %-17s %s\n' "$key" "$(describe "${rc_of[$key]}")"
    fi
done
# Only this launcher's logs (hosts sharing one run folder write the others).
[[ -z ${part[channel]:-} ]] || grep -h '^acoustic-channel:' "$run_dir/acoustic-channel.log" 2>/dev/null | sed 's/^/  /'
((record)) && grep -h 'done:\|error:' "$run_dir/recorder.log" 2>/dev/null | sed 's/^/  /'
for v in "${vehicles[@]}"; do grep -h ': done:' "$run_dir/$v.log"; done 2>/dev/null | sed 's/^/  /'
if ((!ok)); then
    said=$(for key in "${started[@]}"; do grep -h -i -E 'error|abort|no go|no packet|not certified|within' "$run_dir/$key.log"; done)
    [[ -z $said ]] || printf 'formation: FAILED; the nodes said:\n%s\n' "$(sed 's/^/  /' <<<"$said")" >&2
    exit 1
fi
exit 0
