#!/usr/bin/env bash
# Gain design for the modem scenarios (docs/certification.md §18.1): the time of one
# `lmi-tool design` for N = 4 (target ≤ 30 s in release) per scenario, law and
# objective. Not part of scripts/test.sh.
# Usage: scripts/bench-design.sh [release|debug]   (default release; debug reuses the
# dev build of the test suite and is slower: the dev profile is opt-level 1)
set -euo pipefail
cd "$(dirname "$0")/.."
profile="${1:-release}"
case "$profile" in
  release) cargo build --workspace --locked --release --quiet --bin lmi-tool; bin=target/release/lmi-tool ;;
  debug) cargo build --workspace --locked --quiet --bin lmi-tool; bin=target/debug/lmi-tool ;;
  *) echo "error: profile '$profile' is not release or debug" >&2; exit 2 ;;
esac
for sc in paper-tdma-modem paper-aloha-modem; do
  for law in pd baseline; do
    for obj in radius steady-error; do
      echo "== $sc, law $law, objective $obj ($profile)"
      # Exit 1 = no design met the bound (printed): part of the result, not a failure.
      "$bin" design --scenario "scenarios/$sc.toml" --law "$law" --objective "$obj" || [ $? -eq 1 ]
    done
  done
done
