#!/usr/bin/env bash
# The 1000-s paper scenario distributed (seven processes, release build) beside the
# in-process run, in one bench: wall times, where a step's time goes, and the check that
# both give the same trajectories. Builds with cargo (release) — the only script here
# that builds; set CARGO_TARGET_DIR as usual.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
export ROS_DISTRO=kilted
exec cargo bench -p formation-nodes --bench distributed "$@"
