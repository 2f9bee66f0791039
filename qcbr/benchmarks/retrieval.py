"""``qcbr bench retrieval``: time per query of Q-CBR, the metric baseline and the reference loop.

One seeded case base of the largest size is generated (4-object setting: 1 teammate, the ball, 2
opponents; see :mod:`qcbr.generate`); each size uses its first N cases. Each retriever packs once,
then answers the same seeded queries, which come from the same scene distribution as the cases
(the qualitative retriever gets the scene's labels, the metric one its positions). Times are
medians per query in milliseconds on one core, Q-CBR and metric timed in turn on each query; the
reference loop runs on fewer queries and not above :data:`REFERENCE_MAX_SIZE`. Every reference
answer is checked against the vectorised one.
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Callable, Sequence

import numpy as np

from qcbr.cases import CaseBase
from qcbr.cli.output import emit
from qcbr.errors import QcbrError
from qcbr.generate import generate_casebase, random_scenes
from qcbr.metric import MetricRetriever
from qcbr.retrieval import DEFAULT_THRESHOLD, Retriever
from qcbr.retrieval_reference import retrieve_reference

DEFAULT_SIZES = (1000, 10000, 100000, 1000000)
REFERENCE_MAX_SIZE = 100_000
REFERENCE_QUERIES = 5
SETTING = {"teammates": 1, "opponents": 2}


def register(bench_sub: argparse._SubParsersAction) -> None:
    p = bench_sub.add_parser("retrieval", help="Q-CBR vs metric baseline vs reference loop")
    p.add_argument("--sizes", default=",".join(map(str, DEFAULT_SIZES)),
                   help="comma-separated case-base sizes (default %(default)s)")
    p.add_argument("--queries", type=int, default=200, help="queries per size (default %(default)s)")
    p.add_argument("--seed", type=int, default=0, help="seed of cases and queries (default 0)")
    p.add_argument("--threshold", type=float, default=DEFAULT_THRESHOLD,
                   help="Q-CBR SimQ threshold (default %(default)s)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(handler=run)


def parse_sizes(text: str) -> list[int]:
    """The sizes of ``--sizes``: positive integers, comma-separated."""
    try:
        sizes = [int(s) for s in text.split(",")]
    except ValueError:
        sizes = []
    if not sizes or any(n < 1 for n in sizes):
        raise QcbrError(f"--sizes must be positive integers separated by commas, got {text!r}")
    return sorted(set(sizes))


def run(args: argparse.Namespace) -> int:
    if args.queries < 1:
        raise QcbrError(f"--queries must be at least 1, got {args.queries}")
    out = measure(parse_sizes(args.sizes), args.queries, args.seed, args.threshold)
    emit(out, args.json, _table(out))
    return 0


def measure(sizes: Sequence[int], queries: int, seed: int, threshold: float) -> dict:
    """Run the benchmark; the result is the JSON document ``qcbr bench retrieval --json`` prints."""
    rng = np.random.default_rng(seed)
    full = generate_casebase(max(sizes), rng, **SETTING)
    scenes = random_scenes(queries, np.random.default_rng([seed, 1]), **SETTING)
    results = []
    for n in sizes:
        cb = CaseBase(cases=full.cases[:n])
        qcbr = Retriever(cb, threshold=threshold)
        metric = MetricRetriever(cb)
        q_ms, m_ms = interleaved_median_ms(qcbr.retrieve, metric.retrieve, scenes)
        ref_ms = None
        agree = None
        if n <= REFERENCE_MAX_SIZE:
            problems = [p for p, _ in scenes[:REFERENCE_QUERIES]]
            ref_ms = _median_ms(lambda p: retrieve_reference(cb, p, threshold), problems, warmup=0)
            agree = all(retrieve_reference(cb, p, threshold) == qcbr.retrieve(p) for p in problems)
        results.append({
            "size": n,
            "qcbr_ms": q_ms,
            "metric_ms": m_ms,
            "reference_ms": ref_ms,
            "bytes_per_case": qcbr.nbytes / n,
            "metric_bytes_per_case": metric.nbytes / n,
            "metric_over_qcbr": m_ms / q_ms,
            "reference_over_qcbr": None if ref_ms is None else ref_ms / q_ms,
            "reference_agrees": agree,
            "qcbr_fallbacks": sum(qcbr.retrieve(p).fallback for p, _ in scenes),
            "metric_fallbacks": sum(metric.retrieve(s).fallback for _, s in scenes),
        })
    return {"setting": SETTING, "queries": queries, "seed": seed, "threshold": threshold,
            "results": results}


def interleaved_median_ms(qcbr: Callable, metric: Callable, scenes: list) -> tuple[float, float]:
    """Median ms per query of both, timed query by query in turn, so that a change of machine
    load affects both alike."""
    for problem, scene in scenes[:3]:
        qcbr(problem)
        metric(scene)
    q_ns, m_ns = [], []
    for problem, scene in scenes:
        t0 = time.perf_counter_ns()
        qcbr(problem)
        t1 = time.perf_counter_ns()
        metric(scene)
        t2 = time.perf_counter_ns()
        q_ns.append(t1 - t0)
        m_ns.append(t2 - t1)
    return statistics.median(q_ns) / 1e6, statistics.median(m_ns) / 1e6


def _median_ms(fn: Callable, items: list, warmup: int = 3) -> float:
    for item in items[:warmup]:
        fn(item)
    times = []
    for item in items:
        t0 = time.perf_counter_ns()
        fn(item)
        times.append(time.perf_counter_ns() - t0)
    return statistics.median(times) / 1e6


def _table(out: dict) -> str:
    lines = [f"{'cases':>9} {'qcbr ms':>9} {'metric ms':>10} {'ref ms':>9} {'metric/qcbr':>12} "
             f"{'ref/qcbr':>9} {'B/case':>7}"]
    for r in out["results"]:
        ref = "-" if r["reference_ms"] is None else f"{r['reference_ms']:.2f}"
        ratio = "-" if r["reference_over_qcbr"] is None else f"{r['reference_over_qcbr']:.0f}x"
        lines.append(f"{r['size']:>9} {r['qcbr_ms']:>9.3f} {r['metric_ms']:>10.3f} {ref:>9} "
                     f"{r['metric_over_qcbr']:>11.1f}x {ratio:>9} {r['bytes_per_case']:>7.2f}")
    return "\n".join(lines)
