#!/usr/bin/env bash
# The main job: sets up, builds (release), and runs the paper's scenario as the
# distributed system — lmi-tool, acoustic channel, leader and four followers, each its
# own ROS 2 process (pure Rust, no ROS install) on a private ROS_DOMAIN_ID — then the
# in-process reference with both controllers on the same seed, checks that the
# distributed run reproduced it bit for bit, and draws the figures.
# Output: runs/paper/ (distributed/: per-node logs and CSV; pd/, baseline/: in-process
# CSV; summary.md; figures/).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo build --release --locked --workspace --bins
domain=${ROS_DOMAIN_ID:-$((100 + RANDOM % 100))}
rm -rf runs/paper
BIN_DIR=target/release launch-scripts/formation.sh --domain "$domain" --run-dir runs/paper/distributed scenarios/paper.toml "$@"
./target/release/formation-sim run scenarios/paper.toml --out runs/paper
python3 - <<'PY'
# Every column but the formation error (which the channel writes separately).
import pathlib
d, r = pathlib.Path("runs/paper/distributed"), pathlib.Path("runs/paper/pd")
for i in range(5):
    a = [l.rsplit(",", 1)[0] for l in (d / f"auv{i}.csv").read_text().splitlines()]
    b = [l.rsplit(",", 1)[0] for l in (r / f"auv{i}.csv").read_text().splitlines()]
    assert a == b, f"auv{i}: the distributed run differs from the in-process run"
print("distributed run = in-process run, bit for bit (5 vehicles, every recorded step)")
PY
./target/release/formation-figures runs/paper
