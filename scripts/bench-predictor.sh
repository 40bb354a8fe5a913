#!/usr/bin/env bash
# The predictor law beside pd and baseline (docs/modem-study.md, "Three laws side by
# side"; docs/predictor-law.md), in-process `formation-sim` runs (debug build):
#   1. per follower (seed 2022): steady formation error (summary.json's steady_state_error,
#      RMS over the last 100 s), gathering and convergence times, on the paper scenario,
#      the TDMA modem scenario with its shipped gains, and the TDMA modem scenario with the
#      predictor's gains (PREDICTOR_TDMA_GAINS, default "0.001 0.05");
#   2. a chain of 16 followers (a column at 10 m) on the paper channel and on TDMA (17
#      slots of 4 s: a 68 s cycle, samples 68–136 s old): the error against depth and its
#      least-squares growth per hop;
#   3. over N seeds (--seeds N, default 200) of the initial states, TDMA modem: each law's
#      worst follower per seed (the campaign runner, `formation-sim campaign`), with the
#      certificate's verdict of each run.
# Not part of the test command. Results in runs/bench-predictor/, tables on stdout.
#   4. the same on the ALOHA modem with losses (scenarios/paper-aloha-modem.toml).
# Usage: scripts/bench-predictor.sh [--seeds N] [--seeds-only]   (--seeds-only: part 3–4)
set -euo pipefail
cd "$(dirname "$0")/.."
SEEDS=200
ONLY_SEEDS=0
while (($#)); do
    case "$1" in
        --seeds) SEEDS="$2" && shift 2 ;;
        --seeds-only) ONLY_SEEDS=1 && shift ;;
        *) echo "bench-predictor: unknown argument $1 (use --seeds N, --seeds-only)" >&2 && exit 2 ;;
    esac
done
read -r PA PB <<<"${PREDICTOR_TDMA_GAINS:-0.001 0.05}"
OUT=runs/bench-predictor
((ONLY_SEEDS)) && rm -rf "$OUT"/campaign* || rm -rf "$OUT"
mkdir -p "$OUT/scenarios/vehicles" "$OUT/campaigns"
cp scenarios/vehicles/paper-auv.toml "$OUT/scenarios/vehicles/"
cargo build -q --locked --bin formation-sim
SIM=./target/debug/formation-sim
S="$OUT/scenarios"

# Scenario variants, edited by key (a missing key is an error, not a silent no-op).
edit() { # file key=value...
    python3 - "$@" <<'PY'
import re, sys
f, *pairs = sys.argv[1:]
s = open(f).read()
for kv in pairs:
    section, rest = kv.split(".", 1) if kv.split("=")[0].count(".") else ("", kv)
    key, value = rest.split("=", 1)
    head = re.search(r"^\[" + re.escape(section) + r"\][ \t]*(#.*)?$", s, re.M) if section else None
    start = head.end() if head else 0
    nxt = re.search(r"^\[", s[start:], re.M)
    end = start + nxt.start() if nxt else len(s)
    body, n = re.subn(r"^" + re.escape(key) + r"\s*=.*$", f"{key} = {value}", s[start:end], count=1, flags=re.M)
    if n == 0:
        sys.exit(f"bench-predictor: no key {kv.split('=')[0]} in {f}")
    s = s[:start] + body + s[end:]
open(f, "w").write(s)
PY
}
LAWS='["pd", "baseline", "predictor"]'
cp scenarios/paper.toml scenarios/paper-tdma-modem.toml scenarios/paper-aloha-modem.toml "$S/"
edit "$S/paper.toml" "run.controllers=$LAWS"
edit "$S/paper-tdma-modem.toml" "run.controllers=$LAWS"
cp "$S/paper-tdma-modem.toml" "$S/tdma-predictor-gains.toml"
edit "$S/tdma-predictor-gains.toml" 'name="tdma-predictor-gains"' 'run.controllers=["predictor"]' "gains.alpha=$PA" "gains.beta=$PB"

# Chain of 16 on the paper channel: tree-16 with a chain graph and a column at 10 m.
cp scenarios/tree-16.toml "$S/chain-16.toml"
edit "$S/chain-16.toml" 'name="chain-16"' 'run.controllers=["pd", "predictor"]' 'formation.shape="column"' \
    'topology.graph={ kind = "chain" }' 'initial.north=[-170.0, 10.0]' 'initial.east=[-20.0, 20.0]'
# Chain of 16 on TDMA: the modem section of paper-tdma-modem, 17 slots, the chain's
# union as its one mode; pd with the shipped TDMA gains, the predictor with its own.
python3 - "$S/chain-16.toml" "$S/chain-16-tdma.toml" scenarios/paper-tdma-modem.toml <<'PY'
import re, sys
src, dst, modem = sys.argv[1:]
s, m = open(src).read(), open(modem).read()
chan = m[m.index("[channel]\n"):m.index("[topology]")]
chan, n = re.subn(r"order = \[[0-9, ]*\]", "order = [" + ", ".join(map(str, range(17))) + "]", chan)
assert n == 1, "no TDMA order in the modem scenario"
s = re.sub(r"\[channel\]\n[^\[]*", chan, s, count=1)
s = re.sub(r"\[topology\]\n[^\[]*", '[topology]\ngraph = { kind = "chain" }\nmodes = { kind = "all-in-one" }\n\n', s, count=1)
s = s.replace('name = "chain-16"', 'name = "chain-16-tdma"')
open(dst, "w").write(s)
PY
cp "$S/chain-16-tdma.toml" "$S/chain-16-tdma-predictor-gains.toml"
edit "$S/chain-16-tdma.toml" 'run.controllers=["pd"]' 'gains.alpha=0.0001' 'gains.beta=0.015' 'gains.gamma=0.0'
edit "$S/chain-16-tdma-predictor-gains.toml" 'name="chain-16-tdma-predictor-gains"' 'run.controllers=["predictor"]' \
    "gains.alpha=$PA" "gains.beta=$PB" 'gains.gamma=0.0'

if ((ONLY_SEEDS == 0)); then
run() { # scenario label
    local dir="$OUT/runs/$1"
    $SIM run "$S/$1.toml" --certify --out "$dir" >/dev/null
    python3 - "$2" "$dir/summary.json" <<'PY'
import json, sys
label, f = sys.argv[1:]
s = json.load(open(f))
for c in s["controllers"]:
    fs = c["metrics"]["followers"]
    errs = " / ".join(f"{x['steady_state_error']:.3f}" for x in fs) if len(fs) <= 4 else \
        f"{min(x['steady_state_error'] for x in fs):.3f} – {max(x['steady_state_error'] for x in fs):.3f}"
    def t(k):
        v = [x[k] for x in fs]
        return "never" if any(x is None for x in v) else f"{max(v):.1f}"
    cert = c["certificate"]
    cert = cert if isinstance(cert, str) else json.dumps(cert)
    print(f"| {label} | {c['controller']} | {errs} | {t('gathering_time')} | {t('convergence_time')} | {cert[:60]} |")
PY
}

depth() { # scenario
    python3 - "$OUT/runs/$1/summary.json" "$1" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
for c in s["controllers"]:
    e = [x["steady_state_error"] for x in c["metrics"]["followers"]]
    n = len(e)
    xs = range(1, n + 1)
    mx, my = sum(xs) / n, sum(e) / n
    slope = sum((x - mx) * (y - my) for x, y in zip(xs, e)) / sum((x - mx) ** 2 for x in xs)
    print(f"| {sys.argv[2]} | {c['controller']} | " + " ".join(f"{v:.3f}" for v in e) + f" | {slope:+.4f} |")
PY
}

echo "## Per follower, seed 2022 (steady error m, RMS last 100 s; times: worst follower)"
echo "| scenario | law | steady error per follower (m) | gathered (s) | converged (s) | certificate |"
echo "|---|---|---|---|---|---|"
run paper paper
run paper-tdma-modem "tdma, shipped gains"
run tdma-predictor-gains "tdma, α=$PA β=$PB"
echo
echo "## Chain of 16: steady error by depth (follower 1 … 16, m) and least-squares growth per hop (m)"
echo "| scenario | law | error by depth | per hop |"
echo "|---|---|---|---|"
for sc in chain-16 chain-16-tdma chain-16-tdma-predictor-gains; do
    run "$sc" "$sc" >"$OUT/$sc.line"
    depth "$sc"
done
echo
echo "chain summaries:"; cat "$OUT"/chain-16*.line
fi

# Seeds: the campaign runner, one campaign per law (worst follower per run).
campaign() { # name scenario law extra-vary
    cat >"$OUT/campaigns/$1.toml" <<EOF
name = "$1"
scenario = "../scenarios/$2.toml"
controller = "$3"
[vary]
"run.seed" = { range = [1, $SEEDS] }
$4
EOF
    # The runner exits non-zero when a certified run does not converge (its soundness
    # flag); that is a result here, read from its CSV.
    $SIM campaign "$OUT/campaigns/$1.toml" --out "$OUT/campaign-$1" >"$OUT/campaign-$1.log" 2>&1 || true
    python3 - "$OUT/campaign-$1" "$1" <<'PY'
import csv, sys
d, name = sys.argv[1:]
rows = list(csv.DictReader(l for l in open(d + "/results.csv") if not l.startswith("#")))
err = sorted(float(r["steady_state_error_m"]) for r in rows if r["steady_state_error_m"])
cert = sum(r["certified"] == "true" for r in rows)
div = sum(bool(r["diverged_at_s"]) for r in rows)
over = sum(e > 1.0 for e in err)
med = err[len(err) // 2] if err else float("nan")
print(f"| {name} | {len(rows)} | {cert} | {div} | {err[0]:.3f} | {med:.3f} | {err[-1]:.3f} | {over} |")
PY
}
echo
echo "## TDMA modem, seeds 1…$SEEDS: worst follower's steady error per run (m)"
echo "| campaign | runs | certified | diverged | best | median | worst | runs > 1 m |"
echo "|---|---|---|---|---|---|---|---|"
campaign tdma-pd paper-tdma-modem pd ""
campaign tdma-baseline paper-tdma-modem baseline ""
campaign tdma-predictor paper-tdma-modem predictor ""
campaign tdma-predictor-gains tdma-predictor-gains predictor ""
echo
echo "## ALOHA modem with losses, seeds 1…$SEEDS (shipped gains; the predictor also with α=$PA β=$PB)"
echo "| campaign | runs | certified | diverged | best | median | worst | runs > 1 m |"
echo "|---|---|---|---|---|---|---|---|"
cp "$S/paper-aloha-modem.toml" "$S/aloha-predictor-gains.toml"
edit "$S/aloha-predictor-gains.toml" 'name="aloha-predictor-gains"' "gains.alpha=$PA" "gains.beta=$PB"
campaign aloha-pd paper-aloha-modem pd ""
campaign aloha-predictor paper-aloha-modem predictor ""
campaign aloha-predictor-gains aloha-predictor-gains predictor ""
