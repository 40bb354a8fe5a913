#!/usr/bin/env bash
# "Hosts" made of network namespaces on this machine, to run a formation spread over
# several hosts without several machines (docs/distributed.md, Across hosts). Needs root
# and iproute2's `ip`. Nothing is added to the root namespace: the bridge lives in a
# namespace of its own.
#
# usage: netns-hosts.sh up N      make N hosts (2 ≤ N ≤ 16): namespaces PREFIX-0 … PREFIX-(N-1),
#                                 each with eth0 = 10.77.0.(i+1)/24 (multicast routed to it)
#                                 into the bridge br0 of namespace PREFIX-br
#        netns-hosts.sh down      stop everything running in them (SIGTERM, SIGKILL after 2 s)
#                                 and remove them with their links
#        netns-hosts.sh exec I CMD [ARGS…]
#                                 run CMD on host I
#        netns-hosts.sh run [formation.sh options] [scenario.toml]
#                                 one formation.sh per host, all on one run folder: host 0
#                                 starts --only recorder,lmi-tool,channel, hosts 1… the
#                                 vehicles in consecutive blocks (--vehicles A-B); secured
#                                 runs share one keystore made here first. Exit: the worst
#                                 of the launchers' exit codes.
# Environment: NETNS_PREFIX (default auvhost), BIN_DIR (as formation.sh).
set -uo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
prefix=${NETNS_PREFIX:-auvhost}
error() {
    echo "error: $*" >&2
    exit 2
}
usage() { error "usage: $0 up N | down | exec I CMD… | run [formation.sh options] [scenario] (see --help)"; }
[[ $# -ge 1 ]] || usage
[[ $prefix =~ ^[a-z][a-z0-9]{0,9}$ ]] || error "NETNS_PREFIX must be 1–10 lower-case letters and digits, got '$prefix'"
if [[ $1 == -h || $1 == --help ]]; then
    awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "$0"
    exit 0
fi
command -v ip >/dev/null || error "the ip command (iproute2) is missing: apt-get install iproute2"
((EUID == 0)) || error "network namespaces need root: run as root (sudo $0 $*)"

hosts() { # the host namespaces, in order
    ip netns list | awk '{ print $1 }' | grep -E "^$prefix-[0-9]+$" | sort -t- -k2 -n
}
must() { "$@" || error "'$*' failed; '$0 down' removes what was made"; }

case $1 in
    up)
        [[ $# -eq 2 && $2 =~ ^[0-9]+$ ]] && (($2 >= 2 && $2 <= 16)) || error "up takes a number of hosts from 2 to 16, e.g. up 4"
        [[ -z $(hosts) ]] && ! ip netns list | grep -q "^$prefix-br\b" ||
            error "hosts $prefix-* exist already: run '$0 down' first (or set NETNS_PREFIX)"
        br=$prefix-br
        must ip netns add "$br"
        # No IGMP snooping: without a querier the bridge would stop flooding SPDP multicast.
        must ip -n "$br" link add br0 type bridge mcast_snooping 0
        must ip -n "$br" link set br0 up
        for ((i = 0; i < $2; i++)); do
            ns=$prefix-$i
            must ip netns add "$ns"
            # Made inside the namespaces: the pair never exists in the root namespace.
            must ip -n "$br" link add "p$i" type veth peer name eth0 netns "$ns"
            must ip -n "$br" link set "p$i" master br0 up
            must ip -n "$ns" link set lo up
            must ip -n "$ns" addr add "10.77.0.$((i + 1))/24" dev eth0
            must ip -n "$ns" link set eth0 up
            must ip -n "$ns" route replace 224.0.0.0/4 dev eth0
            echo "netns-hosts: $ns eth0 10.77.0.$((i + 1))/24 on bridge $br/br0"
        done
        ;;
    down)
        all=($(hosts))
        ip netns list | grep -q "^$prefix-br\b" && all+=("$prefix-br")
        ((${#all[@]})) || {
            echo "netns-hosts: no $prefix-* namespaces"
            exit 0
        }
        for ns in "${all[@]}"; do ip netns pids "$ns" | xargs -r kill -TERM 2>/dev/null; done
        for ((t = 0; t < 20; t++)); do
            left=0
            for ns in "${all[@]}"; do [[ -z $(ip netns pids "$ns") ]] || left=1; done
            ((left)) || break
            sleep 0.1
        done
        for ns in "${all[@]}"; do
            ip netns pids "$ns" | xargs -r kill -KILL 2>/dev/null
            ip netns del "$ns" && echo "netns-hosts: removed $ns"
        done
        ;;
    exec)
        [[ $# -ge 3 && $2 =~ ^[0-9]+$ ]] || error "exec takes a host number and a command, e.g. exec 0 ip addr"
        ip netns list | grep -q "^$prefix-$2\b" || error "no host $prefix-$2: make hosts with '$0 up N'"
        exec ip netns exec "$prefix-$2" "${@:3}"
        ;;
    run)
        shift
        mapfile -t names < <(hosts)
        ((${#names[@]} >= 2)) || error "run needs at least 2 hosts: make them with '$0 up N'"
        # The options this script decides itself, and the scenario (for its followers).
        args=() run_dir="" insecure=0 keystore=""
        while [[ $# -gt 0 ]]; do
            [[ $1 == --*=* ]] && set -- "${1%%=*}" "${1#*=}" "${@:2}"
            case $1 in
                --only | --vehicles) error "$1 is set per host by netns-hosts.sh run; leave it out" ;;
                --run-dir)
                    [[ $# -ge 2 ]] || error "--run-dir needs a folder"
                    run_dir=$2 && shift 2
                    ;;
                --keystore)
                    [[ $# -ge 2 ]] || error "--keystore needs a keystore folder"
                    keystore=$2 && shift 2
                    ;;
                --insecure) insecure=1 && args+=("$1") && shift ;;
                --domain | --controller | --rate | --timeout | --startup-timeout | --followers-per-process | --live-port)
                    [[ $# -ge 2 ]] || error "$1 needs a value (see formation.sh --help)"
                    args+=("$1" "$2") && shift 2
                    ;;
                -*) args+=("$1") && shift ;;
                *) SCENARIO=$1 && args+=("$1") && shift ;;
            esac
        done
        [[ -f $SCENARIO && -r $SCENARIO ]] || error "scenario $SCENARIO is not a readable file"
        n=$(followers_of "$SCENARIO")
        run_dir=${run_dir:-$ROOT/runs/hosts-$(date +%Y%m%d-%H%M%S)}
        mkdir -p "$run_dir" || error "cannot create the run folder --run-dir $run_dir"
        # One keystore for every host: each launcher would otherwise make its own CA, and
        # participants of different CAs do not authenticate each other.
        if ((!insecure)) && [[ -z $keystore ]]; then
            keystore=$run_dir/keystore
            "$ROOT/scripts/make-keystore.sh" "$keystore" --followers "$n" >"$run_dir/keystore.log" 2>&1 ||
                error "cannot make the keystore $keystore (see $run_dir/keystore.log), or pass --insecure"
        fi
        ((insecure)) || args+=(--keystore "$keystore")
        args+=(--run-dir "$run_dir")
        # Host 0: recorder, lmi-tool, channel; the vehicles 0..n in consecutive blocks.
        per_host=$(((n + 1 + ${#names[@]} - 2) / (${#names[@]} - 1)))
        declare -a part=("--only recorder,lmi-tool,channel")
        for ((k = 1; k < ${#names[@]}; k++)); do
            a=$(((k - 1) * per_host)) b=$((k * per_host - 1 < n ? k * per_host - 1 : n))
            ((a <= n)) && part+=("--vehicles $a-$b")
        done
        pids=()
        stop() {
            trap '' INT TERM
            echo "netns-hosts: stopping the launchers" >&2
            kill -TERM "${pids[@]}" 2>/dev/null
            wait
            exit 130
        }
        trap stop INT TERM
        for ((k = 0; k < ${#part[@]}; k++)); do
            # shellcheck disable=SC2086 # the part is two words
            ip netns exec "${names[k]}" "$HERE/formation.sh" ${part[k]} "${args[@]}" \
                > >(sed -u "s/^/[${names[k]}] /") 2>&1 </dev/null &
            pids+=($!)
            echo "netns-hosts: ${names[k]}: formation.sh ${part[k]}"
        done
        worst=0
        for pid in "${pids[@]}"; do
            wait "$pid"
            rc=$?
            ((rc > worst)) && worst=$rc
        done
        sleep 0.1 # the last prefixed lines
        echo "netns-hosts: every launcher exited; worst exit code $worst; run folder $run_dir"
        exit "$worst"
        ;;
    *) usage ;;
esac
