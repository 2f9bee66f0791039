#!/bin/bash
# Two trees' grids at the same time, one launch each (`--jobs 1`), on the machine's two cores
# (docs/performance.md, "Current figures"): both see the same host at the same moment, which a
# sitting of rounds one after the other cannot promise when the host's speed drifts within minutes.
# Their CPU (user + system, /usr/bin/time) is the figure to compare: each grid's work, under the
# same conditions. Wall time favours the slower tree, which has the machine alone once the faster
# one is done. Run it with nothing else running.
#
#   tests/processes/paired_grids.sh OUT TAG NAME=CLONE NAME=CLONE
#
# Each CLONE is a checkout, as for one_sitting.sh (trees from before the experiment package run
# `python -m sim_bridge.experiment`). Appends "NAME TAG wall W user U sys S" lines to OUT/times.txt,
# keeps each grid's trials in OUT/NAME-TAG, and prints each tree's CPU and the ratio as JSON.
# Both trees run on PY (default: this checkout's .venv); PY_NAME gives tree NAME an interpreter of
# its own (a venv with the same packages), to compare interpreters (docs/performance.md, "The
# interpreter").
set -u
OUT=$1; TAG=$2; shift 2
PY=${PY:-$(cd "$(dirname "$0")/../.." && pwd)/.venv/bin/python}
export NPY_DISABLE_CPU_FEATURES="X86_V4 AVX512_ICL AVX512_SPR" OPENBLAS_CORETYPE=Haswell  # as cross.config.NUMERIC_ENV (its numerics: not its thread count, which is a tree's own to set)
GRID="--trials 20 --seed 7 --scenarios midfield,wing --strategies qcbr,metric,reactive --single-process --jobs 1 --no-plots"
mkdir -p "$OUT"
names=()
python_of() { printenv "PY_$1" || echo "$PY"; }  # any NAME, as before: one that is no shell identifier has no PY_NAME
for tree in "$@"; do
  name=${tree%%=*}; dir=${tree#*=}
  (cd "$dir" && "$(python_of "$name")" -m compileall -q cross processes qcbr sim_bridge $( [ -d experiment ] && echo experiment) >/dev/null)
done
for tree in "$@"; do
  name=${tree%%=*}; dir=${tree#*=}; names+=("$name")
  if [ -d "$dir/experiment" ]; then grid=experiment; else grid=sim_bridge.experiment; fi
  rm -rf "$OUT/$name-$TAG"
  (cd "$dir" && PYTHONPATH="$dir" /usr/bin/time -f "$name $TAG wall %e user %U sys %S" -a -o "$OUT/times.txt" \
      "$(python_of "$name")" -m $grid $GRID --out "$OUT/$name-$TAG" > /dev/null 2> "$OUT/$name-$TAG.err") &
done
wait
"$PY" - "$OUT/times.txt" "$TAG" "${names[@]}" <<'EOF'
import json, sys
path, tag, first, second = sys.argv[1:5]
runs = {}
for line in open(path):
    name, at, _, wall, _, user, _, system = line.split()
    if at == tag:
        runs[name] = {"wall_s": float(wall), "cpu_s": round(float(user) + float(system), 2)}
print(json.dumps({"tag": tag, **runs, f"cpu_{first}_over_{second}": round(runs[first]["cpu_s"] / runs[second]["cpu_s"], 3),
                  f"wall_{first}_over_{second}": round(runs[first]["wall_s"] / runs[second]["wall_s"], 3)}))
EOF
