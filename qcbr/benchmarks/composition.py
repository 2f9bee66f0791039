"""``qcbr bench composition``: composition speed against the targets of issue 3, and reuse accuracy.

Everything is measured in one run, on one core: the measurement runs in a child process with BLAS
limited to one thread (``python -m qcbr.benchmarks.composition``), so the figures do not depend on
what else the machine is doing with its other core.

Speed (OPRA_6): ``warm_query_us`` a lookup in the built table; ``cold_query_ms`` the first query of
a process with nothing prepared (tensors and products built for it); ``table_build_s`` the whole
360,000-entry table, vectorised; ``reference_table_s`` the same table by calling the per-pair
reference algorithm in a loop, extrapolated from a timed seeded sample; ``loop_compose_table_s``
likewise for the single-query production path; ``reuse_ms`` reuse for one executor end to end.

Accuracy of reuse on seeded random metric configurations (field 9 × 6 m, uniform positions and
headings): how often the executor's adapted target region, and whole label, equals the true label
of R_ret seen from the executor, with exact measurements and with the simulator's vision noise
(distance σ = d/10, bearing σ = 3°); ``copy_*`` is the baseline that sends the case's label as is.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from collections import Counter

import msgspec
import numpy as np

from qcbr import eopra
from qcbr.cases import Case
from qcbr.composition import algebra_tensors, compose, compose_reference
from qcbr.composition_table import CompositionTable
from qcbr.errors import QcbrError
from qcbr.reuse import ExecutorView, adapt, reuse

FIELD_HALF_M = (4.5, 3.0)
ROBOT_GAP_M = 0.26  # two 13 cm robot discs cannot be closer
BEARING_NOISE_RAD = math.radians(3.0)
DISTANCE_NOISE_RATIO = 0.1


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``composition`` to the ``qcbr bench`` subcommands."""
    p = sub.add_parser("composition", help="OPRA_6 composition and reuse: speed against targets, reuse accuracy")
    p.add_argument("--samples", type=int, default=20000, help="random configurations for the accuracy study")
    p.add_argument("--reference-pairs", type=int, default=150,
                   help="pairs timed with the reference algorithm to extrapolate the whole table")
    p.add_argument("--seed", type=int, default=0, help="seed of every random draw")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    if args.samples < 1 or args.reference_pairs < 1:
        raise QcbrError("--samples and --reference-pairs must be positive")
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    child = subprocess.run(
        [sys.executable, "-m", "qcbr.benchmarks.composition", str(args.samples),
         str(args.reference_pairs), str(args.seed)],
        env=env, capture_output=True, text=True, check=False,
    )
    if child.returncode != 0:
        raise QcbrError(f"benchmark child failed: {child.stderr.strip().splitlines()[-1:]}")
    result = json.loads(child.stdout)
    if args.json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            print(f"{key:>28}  {value}")
    return 0


def measure(samples: int, reference_pairs: int, seed: int) -> dict:
    """Every figure of the benchmark, in one process; see the module docstring."""
    rng = np.random.default_rng(seed)
    m = eopra.M
    names = eopra.relation_names(m)
    entries = len(names) ** 2

    cold = []
    for a, b in rng.integers(0, len(names), size=(5, 2)):
        algebra_tensors.cache_clear()
        t = time.perf_counter()
        compose(names[a], names[b], m)
        cold.append(time.perf_counter() - t)

    t = time.perf_counter()
    table = CompositionTable.build(m)
    table_build_s = time.perf_counter() - t

    queries = [(names[a], names[b]) for a, b in rng.integers(0, len(names), size=(20000, 2))]
    t = time.perf_counter()
    for a, b in queries:
        table.compose(a, b)
    warm_query_us = (time.perf_counter() - t) / len(queries) * 1e6

    sample = [(names[a], names[b]) for a, b in rng.integers(0, len(names), size=(reference_pairs, 2))]
    t = time.perf_counter()
    for a, b in sample:
        compose_reference(a, b, m)
    reference_table_s = (time.perf_counter() - t) / len(sample) * entries
    t = time.perf_counter()
    for a, b in sample * 10:
        compose(a, b, m)
    loop_compose_table_s = (time.perf_counter() - t) / (10 * len(sample)) * entries

    reuse_ms = _reuse_time_ms(rng)
    accuracy = reuse_accuracy(samples, np.random.default_rng(seed + 1))
    return {
        "warm_query_us": round(warm_query_us, 2),
        "cold_query_ms": round(max(cold) * 1e3, 3),
        "table_build_s": round(table_build_s, 3),
        "reference_table_s": round(reference_table_s, 1),
        "reuse_ms": round(reuse_ms, 3),
        "speedup_vs_reference": round(reference_table_s / table_build_s, 1),
        "loop_compose_table_s": round(loop_compose_table_s, 1),
        "speedup_vs_loop_compose": round(loop_compose_table_s / table_build_s, 1),
        "reference_pairs_timed": len(sample),
        **accuracy,
    }


def _reuse_time_ms(rng: np.random.Generator, runs: int = 2000) -> float:
    """Mean time of Algorithm 5 for a one-executor case (walk to a label, then kick)."""
    cases = [
        msgspec.convert({
            "id": f"bench{k}",
            "problem": {"teammates": [label], "ball": "f,c", "opponents": []},
            "solution": {"coordinator": [{"action": "kick", "target": "goal"}],
                         "teammates": [[{"action": "walk_to", "target": label}, {"action": "kick"}]]},
        }, Case)
        for k, label in enumerate(eopra.LABELS[1:])
    ]
    views = [ExecutorView.from_poses(*_random_poses(rng)[:2]) for _ in range(64)]
    reuse(cases[0], [views[0]])  # warm the shared tensors once, as a running decision process has
    t = time.perf_counter()
    for k in range(runs):
        reuse(cases[k % len(cases)], [views[k % len(views)]])
    return (time.perf_counter() - t) / runs * 1e3


def _random_poses(rng: np.random.Generator) -> tuple[tuple, tuple, tuple]:
    """Coordinator and executor poses and R_ret's point, uniform on the field, robots apart."""
    while True:
        (cx, cy), (ex, ey), (rx, ry) = rng.uniform(-1, 1, size=(3, 2)) * FIELD_HALF_M
        ct, et = rng.uniform(-math.pi, math.pi, size=2)
        if math.hypot(ex - cx, ey - cy) > ROBOT_GAP_M:
            return (cx, cy, ct), (ex, ey, et), (rx, ry)


def _noisy(view: ExecutorView, rng: np.random.Generator) -> ExecutorView:
    b1, b2 = rng.normal(0.0, BEARING_NOISE_RAD, size=2)
    d = view.executor_distance_m
    return ExecutorView(
        executor_bearing_rad=view.executor_bearing_rad + b1,
        executor_distance_m=max(1e-3, d + rng.normal(0.0, DISTANCE_NOISE_RATIO * d)),
        coordinator_bearing_rad=view.coordinator_bearing_rad + b2,
    )


def reuse_accuracy(samples: int, rng: np.random.Generator) -> dict:
    """Fractions of random configurations where the adapted target matches the truth."""
    hits = Counter()
    resolutions = Counter()
    for _ in range(samples):
        coordinator, executor, ret = _random_poses(rng)
        case_label = eopra.label(coordinator, ret)
        truth = eopra.label(executor, ret)
        exact = ExecutorView.from_poses(coordinator, executor)
        for kind, view in (("exact", exact), ("noisy", _noisy(exact, rng))):
            got = adapt(view, case_label)
            resolutions[f"{kind}_{got.resolution}"] += 1
            hits[f"{kind}_region"] += _region(got.target) == _region(truth)
            hits[f"{kind}_label"] += got.target == truth
        hits["copy_region"] += _region(case_label) == _region(truth)
        hits["copy_label"] += case_label == truth
    out = {f"accuracy_{key}": round(hits[key] / samples, 4) for key in
           ("exact_region", "exact_label", "noisy_region", "noisy_label", "copy_region", "copy_label")}
    out["accuracy_samples"] = samples
    out["resolutions"] = dict(sorted(resolutions.items()))
    return out


def _region(label: str) -> str:
    return label.split(",")[0]


if __name__ == "__main__":
    samples, reference_pairs, seed = (int(v) for v in sys.argv[1:4])
    print(json.dumps(measure(samples, reference_pairs, seed)))
