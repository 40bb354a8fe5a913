#!/bin/bash
# A campaign as a Slurm job array of 16 shards, then a merge (docs/campaigns.md, "Clusters").
#
#   bash docs/jobs/campaign.slurm FILE DIR     # from the repository root, on a login node
#   e.g. bash docs/jobs/campaign.slurm scenarios/campaigns/paper-gains.toml runs/paper-gains
#
# Run with bash, this script submits itself as the array below, then the merge job held
# until every task has succeeded. Task i runs the runs of the campaign with id mod 16 = i
# into DIR/results-i-of-16.csv; DIR must be on a file system every node sees. The merge
# writes DIR/merged.csv, the figures into DIR/figures/ and the agreement table into
# DIR/agreement.md. Build the binaries first:
#   cargo build --release --locked --bin formation-sim --bin formation-figures
#
# Site settings: add --partition / --account, and fit the time and cores per task to
# the campaign (a task runs 1/16 of the runs, on --cpus-per-task threads). The cores
# per task can also be set at submission, FORMATION_CPUS_PER_TASK=2 bash ... (sbatch
# has no environment variable for them); a task asking more CPUs than a node has pends
# for ever. Run with bash, the tasks' logs go to DIR/formation-campaign-<job>_<task>.out.
#SBATCH --job-name=formation-campaign
#SBATCH --array=0-15
#SBATCH --cpus-per-task=4
#SBATCH --mem-per-cpu=1G
#SBATCH --time=04:00:00
# A preempted or failed task may run again: the same command resumes its shard.
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output=formation-campaign-%A_%a.out
set -euo pipefail

# The number of shards; --array=0-15 above is the same 16 (the submission below passes
# --array from it, so change it here only).
SHARDS=16

if [ $# -ne 2 ]; then
    echo "error: usage: bash docs/jobs/campaign.slurm FILE DIR (a campaign file, and an output folder on a shared file system)" >&2
    exit 2
fi
FILE=$1
DIR=$2
SIM=${FORMATION_SIM:-target/release/formation-sim}
CPUS_PER_TASK=${FORMATION_CPUS_PER_TASK:-}
FIGURES=${FORMATION_FIGURES:-target/release/formation-figures}

if [ -z "${SLURM_ARRAY_TASK_ID:-}" ]; then
    # Not inside the array: submit it, then the merge held on it.
    for bin in "$SIM" "$FIGURES"; do
        if [ ! -x "$bin" ]; then
            echo "error: $bin is not built; run cargo build --release --locked --bin formation-sim --bin formation-figures, or set FORMATION_SIM / FORMATION_FIGURES" >&2
            exit 2
        fi
    done
    if [ "$SHARDS" -lt 2 ]; then
        echo "error: SHARDS=$SHARDS; a job array needs 2 shards or more (one shard is formation-sim campaign FILE --out DIR)" >&2
        exit 2
    fi
    if [ ! -f "$FILE" ]; then
        echo "error: no campaign file $FILE" >&2
        exit 2
    fi
    cpus=()
    if [ -n "$CPUS_PER_TASK" ]; then
        if ! [[ $CPUS_PER_TASK =~ ^[1-9][0-9]*$ ]]; then
            echo "error: FORMATION_CPUS_PER_TASK=$CPUS_PER_TASK is not a positive whole number of cores" >&2
            exit 2
        fi
        cpus=(--cpus-per-task="$CPUS_PER_TASK")
    fi
    mkdir -p "$DIR"
    array=$(sbatch --parsable --array="0-$((SHARDS - 1))" "${cpus[@]}" \
        --output="$DIR/formation-campaign-%A_%a.out" "$0" "$FILE" "$DIR")
    array=${array%%;*} # --parsable prints "id" or "id;cluster"
    # The merge, then the figures of the whole campaign (the glob is expanded by the job).
    printf -v merge_cmd 'set -e; %q campaign-merge %q/results-*-of-%d.csv --out %q; %q campaign %q > %q' \
        "$SIM" "$DIR" "$SHARDS" "$DIR/merged.csv" "$FIGURES" "$DIR/merged.csv" "$DIR/agreement.md"
    merge=(sbatch --parsable --job-name=formation-campaign-merge --cpus-per-task=1 --time=00:30:00
        --output="$DIR/merge-%j.out" --wrap="$merge_cmd")
    # afterok on an array job waits for all of its tasks; if one fails, the merge is
    # cancelled rather than left waiting for ever.
    job=$("${merge[@]}" --dependency="afterok:$array" --kill-on-invalid-dep=yes)
    echo "submitted the array job $array (tasks 0-$((SHARDS - 1))) and the merge job ${job%%;*}; results in $DIR/merged.csv"
    echo "if a task fails, rerun it alone (it resumes its shard), then merge:"
    printf '  sbatch --array=<i>'
    printf ' %q' "${cpus[@]}" --output="$DIR/formation-campaign-%A_%a.out" "$0" "$FILE" "$DIR"
    printf '\n  '
    printf '%q ' "${merge[@]}"
    echo
    exit 0
fi

# Inside the array: task i is shard i of SHARDS.
if [ "$SLURM_ARRAY_TASK_ID" -ge "$SHARDS" ]; then
    echo "error: array task $SLURM_ARRAY_TASK_ID but SHARDS=$SHARDS; submit --array=0-$((SHARDS - 1))" >&2
    exit 2
fi
status=0
"$SIM" campaign "$FILE" --out "$DIR" --shard "$SLURM_ARRAY_TASK_ID/$SHARDS" \
    --threads "${SLURM_CPUS_PER_TASK:-1}" || status=$?
# Exit status 3: the shard is complete, but the certificate accepted a run that did not
# converge (formation-sim's warning above names the count). The results are whole, so
# the task has succeeded and the merge must run; its agreement table shows those runs.
if [ "$status" -eq 3 ]; then
    echo "note: shard $SLURM_ARRAY_TASK_ID/$SHARDS holds certified runs that did not converge; see $DIR/agreement.md after the merge" >&2
    exit 0
fi
exit "$status"
