# Shared settings of the launch scripts (sourced, not run).
# BIN_DIR: folder of the built nodes (default target/release of the repository); the
# scripts never build anything themselves.
HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
ROOT=$(cd "$HERE/.." && pwd)
BIN_DIR=${BIN_DIR:-$ROOT/target/release}
SCENARIO=${SCENARIO:-$ROOT/scenarios/paper.toml}
export ROS_DISTRO=kilted
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-0}

# Flags that every node gets, from formation.sh and from the by-hand scripts alike
# (appended after each node's own flags): a flag all nodes need is added here, in one line.
NODE_ARGS=()

need_bin() {
    if [[ ! -x "$BIN_DIR/$1" ]]; then
        echo "error: $BIN_DIR/$1 not found; build it with 'cargo build --release -p formation-nodes' or point BIN_DIR at the binaries" >&2
        exit 2
    fi
}

# Number of followers N in a scenario file (vehicles are 0..=N): the [[followers]] tables,
# or `followers = N` under [formation] (generated shapes, docs/model.md).
followers_of() {
    local n
    n=$(grep -c '^\[\[followers\]\]' "$1")
    ((n > 0)) || n=$(awk '/^\[formation\]/{f=1;next} /^\[/{f=0} f && $1=="followers"{print $3; exit}' "$1")
    echo "${n:-0}"
}
