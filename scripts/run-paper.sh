#!/usr/bin/env bash
# The main job: sets up, builds (release), and runs the paper's scenario as the
# distributed system — lmi-tool, acoustic channel, leader and four followers, each its
# own ROS 2 process (pure Rust, no ROS install) on a private ROS_DOMAIN_ID, recorded
# into a rosbag2 MCAP bag — once with the PD law and once with the baseline; then the
# in-process reference with both controllers on the same seed, checks that the
# distributed runs reproduced it bit for bit, that every step of every vehicle is in
# each bag (formation.sh fails otherwise, and so does `formation-bag export`) and that the
# bags' export is the run (scripts/check-export.py), and draws the figures from the bags
# and from the in-process run.
# Output: runs/paper/ (distributed-pd/, distributed-baseline/: per-node logs, CSV and
# bag/; recorded/: the bags exported, figures/ drawn from them; pd/, baseline/:
# in-process CSV; summary.md; figures/).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo build --release --locked --workspace --bins
domain=${ROS_DOMAIN_ID:-$((100 + RANDOM % 100))}
rm -rf runs/paper
for controller in pd baseline; do
    BIN_DIR=target/release launch-scripts/formation.sh --domain "$domain" --controller $controller \
        --run-dir runs/paper/distributed-$controller scenarios/paper.toml "$@"
    ./target/release/formation-bag export runs/paper/distributed-$controller/bag --scenario scenarios/paper.toml \
        --controller $controller --out runs/paper/recorded
done
./target/release/formation-sim run scenarios/paper.toml --out runs/paper
python3 - <<'PY'
# Every column but the formation error (which the channel writes separately).
import pathlib
for c in ("pd", "baseline"):
    d, r = pathlib.Path(f"runs/paper/distributed-{c}"), pathlib.Path(f"runs/paper/{c}")
    for i in range(5):
        a = [l.rsplit(",", 1)[0] for l in (d / f"auv{i}.csv").read_text().splitlines()]
        b = [l.rsplit(",", 1)[0] for l in (r / f"auv{i}.csv").read_text().splitlines()]
        assert a == b, f"{c}, auv{i}: the distributed run differs from the in-process run"
    print(f"{c}: distributed run = in-process run, bit for bit (5 vehicles, every recorded step)")
PY
for controller in pd baseline; do
    grep -h 'every step of every vehicle is in the bag' runs/paper/distributed-$controller/recorder.log |
        sed "s/^/$controller: /"
    printf '%s: ' $controller
    python3 scripts/check-export.py runs/paper/recorded/$controller runs/paper/$controller 5
done
./target/release/formation-figures runs/paper/recorded
./target/release/formation-figures runs/paper
