"""``qcbr bench NAME``: the benchmarks of :mod:`qcbr.benchmarks`, one sub-subcommand each."""

from __future__ import annotations

import argparse
import importlib

# Modules under qcbr/benchmarks/, each exposing register(bench_subparsers).
BENCHMARKS = ("retrieval", "composition")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="measure speed (JSON with --json)")
    bench_sub = p.add_subparsers(dest="benchmark", required=True, metavar="BENCHMARK")
    for name in BENCHMARKS:
        importlib.import_module(f"qcbr.benchmarks.{name}").register(bench_sub)
