#!/usr/bin/env bash
# Fleet scale (issue 13): N = 4, 16, 64 followers distributed beside the in-process run
# and the DDS floor of the same process layout (lockstep-floor), with where a step goes.
# Release build; prints markdown tables (docs/distributed.md "Fleet scale").
# FLEET_CASES=4,16 picks cases; FLEET_REPEAT=3 repeats each layout (median reported).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
export ROS_DISTRO=kilted
exec cargo bench -p formation-nodes --bench fleet "$@"
