#!/usr/bin/env bash
# Starts one vehicle by hand: auv.sh <id> [auv-node options…]
# id 0 is the leader, 1..N followers. Environment: SCENARIO (default
# scenarios/paper.toml), ROS_DOMAIN_ID (default 0), BIN_DIR, RUN_DIR (optional).
# Nodes may be started in any order; each waits for the others (see docs/distributed.md).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
if [[ $# -lt 1 || ! $1 =~ ^[0-9]+$ ]]; then
    echo "usage: $0 <id> [auv-node options…]   (id 0 = leader)" >&2
    exit 2
fi
id=$1; shift
need_bin auv-node
role=follower; [[ $id == 0 ]] && role=leader
args=(--role "$role" --id "$id" --scenario "$SCENARIO")
[[ -n ${RUN_DIR:-} ]] && args+=(--run-dir "$RUN_DIR")
exec "$BIN_DIR/auv-node" "${args[@]}" "${NODE_ARGS[@]}" "$@"
