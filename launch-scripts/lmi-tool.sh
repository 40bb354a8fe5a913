#!/usr/bin/env bash
# Starts the lmi-tool node by hand: lmi-tool.sh [lmi-tool-node options…]
# It certifies the scenario's gains once and keeps serving the latched result until
# stopped (Ctrl-C). Environment as for auv.sh.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
need_bin lmi-tool-node
exec "$BIN_DIR/lmi-tool-node" --scenario "$SCENARIO" "${NODE_ARGS[@]}" "$@"
