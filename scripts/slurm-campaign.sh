#!/usr/bin/env bash
# docs/jobs/campaign.slurm on a real Slurm, kept true (docs/campaigns.md, "Clusters"):
# installs Debian's slurm-wlm and munge if missing, starts a one-node cluster of this
# machine (munged, slurmctld, slurmd, by hand: no systemd), submits the job file's 16
# shards and merge, waits, checks that the merged table equals a local run of the same
# campaign byte for byte, then stops the daemons it started.
#
#   bash scripts/slurm-campaign.sh [CAMPAIGN]
#       default scenarios/campaigns/paper-seeds-short.toml (32 seeds of the paper study)
#   FORMATION_SIM=... FORMATION_FIGURES=... bash scripts/slurm-campaign.sh   # built binaries
#
# Runs as root (it installs packages and starts daemons). Everything it writes is under
# target/slurm-campaign/ (slurm.conf, state, logs, the Slurm run and the local run);
# nothing in /etc is changed but what the Debian packages install. Exit 0 when the
# tables are equal, 1 when they differ or the job failed, 2 on a set-up problem.
# SLURM_CAMPAIGN_CPUS caps the node's CPUs (default: all of them); the cores per task
# are min(4, that), as the job file's --cpus-per-task=4 cannot run on a smaller node.
set -euo pipefail
cd "$(dirname "$0")/.."
repo=$PWD

campaign=${1:-scenarios/campaigns/paper-seeds-short.toml}
fail() { echo "error: $*" >&2; exit 2; }
[ $# -le 1 ] || fail "usage: bash scripts/slurm-campaign.sh [CAMPAIGN] (one campaign file)"
[ -f "$campaign" ] || fail "no campaign file $campaign"
[ "$(id -u)" -eq 0 ] || fail "run as root: this script installs slurm-wlm and munge and starts their daemons"

# --- Slurm and munge from the distribution -------------------------------------------
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null || ! command -v munged >/dev/null \
    || ! command -v sbatch >/dev/null; then
    echo "installing slurm-wlm and munge (apt-get)"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq || fail "apt-get update failed; install slurm-wlm and munge by hand"
    apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null \
        || fail "apt-get install slurm-wlm munge failed"
fi
echo "slurm: $(slurmctld -V)"

# A cluster already running here is someone else's: this script does not touch it.
for d in slurmctld slurmd; do
    if pid=$(pgrep -x "$d"); then
        fail "a $d is already running (pid $(echo $pid)); stop it first, or submit to that cluster with bash docs/jobs/campaign.slurm"
    fi
done

work=$repo/target/slurm-campaign
rm -rf "$work/run" "$work/local" "$work/state" "$work/spool"
mkdir -p "$work"/{state,spool,log,run,local}
conf=$work/slurm.conf
host=$(hostname -s)
node_cpus=$(nproc)
if [ -n "${SLURM_CAMPAIGN_CPUS:-}" ]; then
    [[ $SLURM_CAMPAIGN_CPUS =~ ^[1-9][0-9]*$ ]] && [ "$SLURM_CAMPAIGN_CPUS" -le "$node_cpus" ] \
        || fail "SLURM_CAMPAIGN_CPUS=$SLURM_CAMPAIGN_CPUS: give 1 to $node_cpus (this machine's CPUs)"
    node_cpus=$SLURM_CAMPAIGN_CPUS
fi
cpus_per_task=$((node_cpus < 4 ? node_cpus : 4))
# 90 % of the memory, in MB: the node is drained if it reports less than it is said to have.
mem_mb=$(awk '/^MemTotal:/ { print int($2 / 1024 * 0.9) }' /proc/meminfo)
cat > "$conf" <<CONF
# Written by scripts/slurm-campaign.sh: a one-node cluster of this machine.
ClusterName=formation
SlurmctldHost=$host
AuthType=auth/munge
CredType=cred/munge
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/log/slurmctld.log
SlurmdLogFile=$work/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MinJobAge=600
NodeName=$host CPUs=$node_cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF=$conf

# --- The daemons: started here, stopped on exit -------------------------------------
started_munged=
stop_daemons() {
    local status=$?
    for d in slurmd slurmctld; do
        local f=$work/$d.pid
        if [ -s "$f" ]; then
            local pid
            pid=$(cat "$f")
            if kill "$pid" 2>/dev/null; then
                for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.2; done
                kill -0 "$pid" 2>/dev/null && kill -9 "$pid" 2>/dev/null
                echo "stopped $d (pid $pid)"
            fi
            rm -f "$f"
        fi
    done
    if [ -n "$started_munged" ]; then
        kill "$started_munged" 2>/dev/null && echo "stopped munged (pid $started_munged)"
    fi
    exit "$status"
}
trap stop_daemons EXIT
trap 'exit 130' INT TERM

if pgrep -x munged >/dev/null; then
    echo "munged is already running: using it"
else
    key=/etc/munge/munge.key
    if [ ! -s "$key" ]; then
        mkdir -p /etc/munge
        dd if=/dev/urandom bs=1 count=1024 of="$key" status=none
    fi
    chown munge:munge /etc/munge "$key"
    chmod 700 /etc/munge
    chmod 400 "$key"
    mkdir -p /run/munge /var/lib/munge /var/log/munge
    chown munge:munge /run/munge /var/lib/munge /var/log/munge
    runuser -u munge -- munged
    started_munged=$(cat /run/munge/munged.pid 2>/dev/null || pgrep -x -u munge munged)
    echo "started munged (pid $started_munged)"
fi
munge -n | unmunge >/dev/null || fail "munge does not work (munge -n | unmunge); see /var/log/munge/munged.log"

# Daemons and the jobs they start run at low priority: the machine is shared.
nice -n 10 slurmctld -f "$conf"
for _ in $(seq 50); do [ -s "$work/slurmctld.pid" ] && break; sleep 0.2; done
echo "started slurmctld (pid $(cat "$work/slurmctld.pid"))"
nice -n 10 slurmd -f "$conf"
for _ in $(seq 50); do [ -s "$work/slurmd.pid" ] && break; sleep 0.2; done
echo "started slurmd (pid $(cat "$work/slurmd.pid"))"
state=
for _ in $(seq 60); do
    state=$(sinfo -h -n "$host" -o %T 2>/dev/null || true)
    [ "$state" = idle ] && break
    sleep 1
done
[ "$state" = idle ] || fail "node $host is '${state:-unknown}' after 60 s, not idle; see $work/log/"
echo "node $host idle: $node_cpus CPUs, ${cpus_per_task} per task"

# --- The campaign on Slurm ----------------------------------------------------------
# A debug build (the runs are short); FORMATION_SIM and FORMATION_FIGURES, both set, name
# binaries already built instead, as for the job file.
if [ -n "${FORMATION_SIM:-}" ] && [ -n "${FORMATION_FIGURES:-}" ]; then
    for bin in "$FORMATION_SIM" "$FORMATION_FIGURES"; do
        [ -x "$bin" ] || fail "$bin (FORMATION_SIM / FORMATION_FIGURES) is not an executable"
    done
    FORMATION_SIM=$(realpath "$FORMATION_SIM") FORMATION_FIGURES=$(realpath "$FORMATION_FIGURES")
    echo "using $FORMATION_SIM and $FORMATION_FIGURES"
else
    cargo build --locked --quiet --bin formation-sim --bin formation-figures
    FORMATION_SIM=$repo/target/debug/formation-sim FORMATION_FIGURES=$repo/target/debug/formation-figures
fi
export FORMATION_SIM FORMATION_FIGURES
start=$(date +%s)
submitted=$(FORMATION_CPUS_PER_TASK=$cpus_per_task bash docs/jobs/campaign.slurm "$campaign" "$work/run")
echo "$submitted"
array=$(sed -n 's/^submitted the array job \([0-9]*\) .*/\1/p' <<<"$submitted")
merge=$(sed -n 's/.* and the merge job \([0-9]*\);.*/\1/p' <<<"$submitted")
[ -n "$array" ] && [ -n "$merge" ] || { echo "error: could not read the job ids from campaign.slurm's output" >&2; exit 1; }
timeout_s=${SLURM_CAMPAIGN_TIMEOUT:-1800}
while squeue -h -j "$array,$merge" 2>/dev/null | grep -q .; do
    if [ $(($(date +%s) - start)) -gt "$timeout_s" ]; then
        squeue -j "$array,$merge" >&2 || true
        scancel "$array" "$merge" || true
        echo "error: the jobs did not finish within $timeout_s s (SLURM_CAMPAIGN_TIMEOUT)" >&2
        exit 1
    fi
    sleep 2
done
slurm_s=$(($(date +%s) - start))
merge_state=$(scontrol show job "$merge" 2>/dev/null | sed -n 's/.*JobState=\([A-Z_]*\).*/\1/p')
array_states=$(scontrol show job "$array" 2>/dev/null | sed -n 's/.*JobState=\([A-Z_]*\).*/\1/p' | sort | uniq -c | tr -s ' ' | tr '\n' ',')
echo "array job $array: tasks${array_states%,}; merge job $merge: ${merge_state:-gone}; ${slurm_s} s from submission"
if [ "$merge_state" != COMPLETED ] || [ ! -s "$work/run/merged.csv" ]; then
    echo "error: the merge did not complete; task logs in $work/run/, daemon logs in $work/log/" >&2
    tail -n 5 "$work"/run/*.out >&2 || true
    exit 1
fi

# --- The same campaign locally, and the comparison ----------------------------------
start=$(date +%s)
status=0
nice -n 10 "$FORMATION_SIM" campaign "$campaign" --out "$work/local" --threads "$node_cpus" \
    >"$work/local/stdout.txt" 2>"$work/local/stderr.txt" || status=$?
local_s=$(($(date +%s) - start))
# 3: complete, with certified runs that did not converge (the tables still compare).
[ "$status" -eq 0 ] || [ "$status" -eq 3 ] || { cat "$work/local/stderr.txt" >&2; echo "error: the local run failed ($status)" >&2; exit 1; }
"$FORMATION_FIGURES" campaign "$work/local/results.csv" --out "$work/local/figures" \
    >"$work/local/agreement.md" 2>/dev/null
echo "local run: ${local_s} s on $node_cpus threads"
runs=$(($(wc -l <"$work/local/results.csv") - 2))
if cmp -s "$work/run/merged.csv" "$work/local/results.csv" && cmp -s "$work/run/agreement.md" "$work/local/agreement.md"; then
    echo "equal: the merged table of the 16 Slurm shards is the local run's byte for byte ($runs runs; the result file holds no wall time), and so is the agreement table:"
    cat "$work/local/agreement.md"
    exit 0
fi
echo "error: the Slurm run and the local run differ:" >&2
diff "$work/run/merged.csv" "$work/local/results.csv" | head -n 20 >&2 || true
diff "$work/run/agreement.md" "$work/local/agreement.md" | head -n 20 >&2 || true
exit 1
