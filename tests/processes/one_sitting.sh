#!/bin/bash
# Throughput of several trees in one sitting (docs/performance.md, "Current figures"): for each of
# ROUNDS rounds and each tree in turn, the 120-trial grid (wall and CPU from /usr/bin/time, its
# trials kept), `bench --json` and `chain_bench.py`, into OUT. Run it with nothing else running.
#
#   tests/processes/one_sitting.sh OUT NAME=CLONE [NAME=CLONE ...]
#
# Each CLONE is a checkout (e.g. `git clone . /tmp/base && git -C /tmp/base checkout ca04711`);
# trees from before the experiment package (ca04711) run `python -m sim_bridge.experiment` and
# `python -m processes bench` (whose CPU sample period of 0.5 s gives a single-process trial on a
# fast machine too few samples: set `_CPU_SAMPLE_S = 0.05` in its processes/bench.py first).
# Every clone's sources are compiled first, as `make` does.
set -u
OUT=$1; shift
ROUNDS=${ROUNDS:-3}
PY=${PY:-$(cd "$(dirname "$0")/../.." && pwd)/.venv/bin/python}
export NPY_DISABLE_CPU_FEATURES="X86_V4 AVX512_ICL AVX512_SPR" OPENBLAS_CORETYPE=Haswell  # as cross.config.NUMERIC_ENV (its numerics: not its thread count, which is a tree's own to set)
GRID="--trials 20 --seed 7 --scenarios midfield,wing --strategies qcbr,metric,reactive --single-process --jobs 2 --no-plots"
mkdir -p "$OUT"
for tree in "$@"; do
  dir=${tree#*=}
  (cd "$dir" && "$PY" -m compileall -q cross processes qcbr sim_bridge $( [ -d experiment ] && echo experiment) tests >/dev/null)
done
for round in $(seq "$ROUNDS"); do
  for tree in "$@"; do
    name=${tree%%=*}; dir=${tree#*=}
    if [ -d "$dir/experiment" ]; then grid=experiment; bench=experiment; else grid=sim_bridge.experiment; bench=processes; fi
    run="$OUT/$name-$round"; rm -rf "$run"
    (cd "$dir" && PYTHONPATH="$dir" /usr/bin/time -f "$name $round grid wall %e user %U sys %S" -a -o "$OUT/times.txt" \
        "$PY" -m $grid $GRID --out "$run" > /dev/null 2> "$run.err")
    (cd "$dir" && PYTHONPATH="$dir" "$PY" -m $bench bench --json 2>/dev/null | tail -1 > "$OUT/$name-$round-bench.json")
    (cd "$dir" && PYTHONPATH="$dir" "$PY" tests/processes/chain_bench.py 2>/dev/null | tail -1 > "$OUT/$name-$round-chain.json")
    echo "$name round $round done $(date +%T), load $(cut -d' ' -f1-3 /proc/loadavg)"
  done
done
