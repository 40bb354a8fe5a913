#!/usr/bin/env bash
# Installs what a fresh machine (Rust toolchain, gcc, Python only) lacks, once:
# the system OpenBLAS and gfortran runtime that Clarabel's SDP support links against,
# OpenSSL (headers for DDS Security in the nodes, the CLI for scripts/make-keystore.sh),
# Chromium (headless: the live page's screenshot test, docs/live.md).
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
