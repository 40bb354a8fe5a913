#!/usr/bin/env bash
# Runs every cargo-fuzz target of fuzz/ for a set time and writes the table (target,
# executions, coverage, corpus, crashes) to target/fuzz-table.md. Needs the nightly
# toolchain and cargo-fuzz (installed here if missing). Not in the test command: the kept
# inputs (fuzz/regressions/) are replayed on stable by nodes/tests/it/fuzz_replay.rs.
#   bash scripts/bench-fuzz.sh [SECONDS_PER_TARGET]   (default 600; docs/fuzzing.md)
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-600}
case "$secs" in ''|*[!0-9]*) echo "error: SECONDS_PER_TARGET must be a whole number of seconds, not '$secs'" >&2; exit 2;; esac
command -v cargo-fuzz >/dev/null || cargo install cargo-fuzz --locked
targets=$(sed -n 's/^name = "\(.*\)"$/\1/p' fuzz/Cargo.toml | grep -v auv-formation-fuzz)
cargo +nightly fuzz build --fuzz-dir fuzz >/dev/null
mkdir -p target
table=target/fuzz-table.md
{
  echo "| target | seconds | executions | exec/s | coverage (edges) | features | corpus | crashes |"
  echo "| --- | --- | --- | --- | --- | --- | --- | --- |"
} > "$table"
for t in $targets; do
  corpus=fuzz/corpus/$t
  mkdir -p "$corpus"
  # Seeds: the kept inputs and, for the file parsers, the shipped files.
  cp -n fuzz/regressions/$t/* "$corpus"/ 2>/dev/null || true
  case $t in
    scenario) cp -n scenarios/*.toml "$corpus"/ ;;
    vehicle_file) cp -n scenarios/vehicles/*.toml "$corpus"/ ;;
    campaign) cp -n scenarios/campaigns/*.toml "$corpus"/ ;;
  esac
  log=target/fuzz-$t.log
  set +e
  cargo +nightly fuzz run --fuzz-dir fuzz "$t" "$corpus" -- -max_total_time="$secs" -rss_limit_mb=2048 -timeout=10 -print_final_stats=1 >"$log" 2>&1
  rc=$?
  set -e
  runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | cut -d' ' -f2)
  ft=$(grep -o 'ft: [0-9]*' "$log" | tail -1 | cut -d' ' -f2)
  files=$(ls "$corpus" | wc -l)
  crashes=$(ls fuzz/artifacts/$t 2>/dev/null | wc -l)
  echo "| $t | $secs | ${runs:-?} | ${rate:-?} | ${cov:-?} | ${ft:-?} | $files | $crashes (exit $rc) |" >> "$table"
  echo "$t: exit $rc, ${runs:-?} executions, ${crashes} crash files (log $log)" >&2
done
cat "$table"
