#!/usr/bin/env bash
# Starts the recorder by hand: record.sh [BAG_DIR] [formation-recorder options…]
# Records every topic of the formation into the rosbag2 bag BAG_DIR (default
# ${RUN_DIR:-runs}/bag-<date>); start it before the channel so step 0 is recorded; it
# stops by itself after the run's END (or on Ctrl-C) and finishes the bag.
# Exit 6: the bag could not be written to the end (file-size limit reached: the bag is
# finished with what it holds; or a write error such as ENOSPC/EIO: the last log line
# names the file and the error, `formation-bag reindex BAG_DIR` rebuilds its index).
# Environment as for auv.sh.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
need_bin formation-recorder
out=${RUN_DIR:-$ROOT/runs}/bag-$(date +%Y%m%d-%H%M%S)
if [[ $# -gt 0 && $1 != -* ]]; then out=$1; shift; fi
exec "$BIN_DIR/formation-recorder" --scenario "$SCENARIO" --out "$out" "${NODE_ARGS[@]}" "$@"
