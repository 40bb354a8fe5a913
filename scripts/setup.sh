#!/usr/bin/env bash
# Installs what a fresh machine (Rust toolchain, gcc, Python only) lacks, once:
# the system OpenBLAS and gfortran runtime that Clarabel's SDP support links against,
# OpenSSL (headers for DDS Security in the nodes, the CLI for scripts/make-keystore.sh),
# Chromium (headless: the live page's screenshot test, docs/live.md), and the npm packages
# of tests/foxglove (Foxglove's official client and schemas).
# Idempotent and quiet when everything is there.
set -euo pipefail
need=()
for pkg in libopenblas-dev libgfortran-12-dev fonts-dejavu-core libssl-dev pkg-config openssl chromium; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || need+=("$pkg")
done
# iproute2 and nftables: the namespace hosts and their packet loss (nodes/tests/it/hosts.rs).
for pkg in iproute2 nftables; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || need+=("$pkg")
done
if [ ${#need[@]} -gt 0 ]; then
  echo "setup: installing ${need[*]}" >&2
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need[@]}" >/dev/null
fi
# Foxglove's own client and schemas (npm), which judge the live view
# (tests/foxglove/conformance.mjs, run by nodes/tests/it/live.rs). Pinned by the lock file.
fox=tests/foxglove
if ! command -v npm >/dev/null; then
  echo "setup: npm not found; install Node.js ≥ 18 with npm (the live view's conformance test runs Foxglove's official client)" >&2
  exit 1
fi
if [ ! -d "$fox/node_modules" ] || [ "$fox/package-lock.json" -nt "$fox/node_modules/.package-lock.json" ]; then
  echo "setup: npm ci in $fox" >&2
  npm ci --prefix "$fox" --no-audit --no-fund --silent >/dev/null
fi
