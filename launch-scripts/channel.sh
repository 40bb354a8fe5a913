#!/usr/bin/env bash
# Starts the acoustic-channel node by hand: channel.sh [acoustic-channel options…]
# (e.g. --rate 10 to pace at 10× real time). Environment as for auv.sh.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
need_bin acoustic-channel
args=(--scenario "$SCENARIO")
[[ -n ${RUN_DIR:-} ]] && args+=(--run-dir "$RUN_DIR")
exec "$BIN_DIR/acoustic-channel" "${args[@]}" "${NODE_ARGS[@]}" "$@"
