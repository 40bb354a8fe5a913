#!/usr/bin/env bash
# The main job: sets up, builds (release), and runs the paper's scenario as the
# distributed system — lmi-tool, acoustic channel, leader and four followers, each its
# own ROS 2 process (pure Rust, no ROS install) on a private ROS_DOMAIN_ID, recorded
# into a rosbag2 MCAP bag — once for each law of the scenario's run.controllers (the PD
# law and the baseline); then the in-process reference with both controllers on the same
# seed, checks that the distributed runs reproduced it bit for bit, that every step of every
# vehicle is in each bag (formation.sh fails otherwise, and so does `formation-bag export`)
# and that the bags' export is the run (scripts/check-export.py), and draws the figures
# from the bags and from the in-process run.
# Each law's own closed loop is certified first (lmi-tool certify --law): a certified law
# runs gated by its certificate (the followers verify its proof); a law that is not
# certified runs with --allow-uncertified, said here, in its certificate-LAW.txt and in
# the summaries and figures — never called certified.
# Output: runs/paper/ (certificate-LAW.txt; distributed-LAW/: per-node logs, CSV and
# bag/; recorded/: the bags exported, figures/ drawn from them; LAW/: in-process CSV;
# summary.md, summary.json; figures/).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo build --release --locked --workspace --bins
domain=${ROS_DOMAIN_ID:-$((100 + RANDOM % 100))}
scenario=scenarios/paper.toml
rm -rf runs/paper
mkdir -p runs/paper
laws=$(./target/release/formation-sim check "$scenario" --laws)
for law in $laws; do
    gate=()
    if ./target/release/lmi-tool certify --scenario "$scenario" --law "$law" >"runs/paper/certificate-$law.txt"; then
        echo "run-paper: the $law law is certified with the scenario's gains (runs/paper/certificate-$law.txt)"
    else
        echo "run-paper: the $law law is NOT certified with the scenario's gains (runs/paper/certificate-$law.txt): it runs UNCERTIFIED (--allow-uncertified)"
        gate=(--allow-uncertified)
    fi
    BIN_DIR=target/release launch-scripts/formation.sh --domain "$domain" --controller "$law" "${gate[@]}" \
        --run-dir "runs/paper/distributed-$law" "$scenario" "$@"
    ./target/release/formation-bag export "runs/paper/distributed-$law/bag" --scenario "$scenario" \
        --controller "$law" --out runs/paper/recorded
done
./target/release/formation-sim run "$scenario" --certify --out runs/paper
LAWS="$laws" python3 - <<'PY'
# Every column but the formation error (which the channel writes separately).
import os, pathlib
for c in os.environ["LAWS"].split():
    d, r = pathlib.Path(f"runs/paper/distributed-{c}"), pathlib.Path(f"runs/paper/{c}")
    for i in range(5):
        a = [l.rsplit(",", 1)[0] for l in (d / f"auv{i}.csv").read_text().splitlines()]
        b = [l.rsplit(",", 1)[0] for l in (r / f"auv{i}.csv").read_text().splitlines()]
        assert a == b, f"{c}, auv{i}: the distributed run differs from the in-process run"
    print(f"{c}: distributed run = in-process run, bit for bit (5 vehicles, every recorded step)")
PY
for controller in $laws; do
    grep -h 'every step of every vehicle is in the bag' runs/paper/distributed-$controller/recorder.log |
        sed "s/^/$controller: /"
    printf '%s: ' $controller
    python3 scripts/check-export.py runs/paper/recorded/$controller runs/paper/$controller 5
done
./target/release/formation-figures runs/paper/recorded
./target/release/formation-figures runs/paper
