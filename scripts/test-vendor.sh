#!/usr/bin/env bash
# Runs RustDDS's own unit tests of the modules the patches of vendor/patches/rustdds touch
# (vendor/README.md): the release's fragment-assembler tests and the tests the patches add.
# RustDDS builds standalone here (it is not a workspace member), with its `security`
# feature and the release's own Cargo.lock, in target/vendor-rustdds: it shares nothing
# with the workspace's build, hence a named script and not part of scripts/test.sh.
# Cost: the first run about 5 min on 2 shared cores (builds RustDDS and its dependencies),
# then under a second (vendor/README.md).
# Patch 0001 (secure discovery) has no unit test; nodes/tests/it/security.rs covers it.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/check-vendor.sh
CARGO_TARGET_DIR="$PWD/target/vendor-rustdds" cargo test --manifest-path vendor/rustdds/Cargo.toml \
  --locked --features security --lib -- rtps::fragment_assembler rtps::dp_event_loop "$@"
