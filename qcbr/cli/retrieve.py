"""``qcbr retrieve --casebase FILE --problem FILE``: Algorithm 1 (or the metric baseline) once."""

from __future__ import annotations

import argparse

import msgspec

from qcbr.casebase_io import load_casebase, load_problem
from qcbr.cli.output import emit
from qcbr.errors import QcbrError
from qcbr.metric import CLEARANCE_M, COST_THRESHOLD_M, MetricRetriever
from qcbr.retrieval import DEFAULT_THRESHOLD, DEFAULT_TOP, Retriever
from qcbr.similarity import MATCHINGS


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("retrieve", help="retrieve the case for a problem")
    p.add_argument("--casebase", required=True, help="case-base file (qcbr-casebase/1)")
    p.add_argument("--problem", required=True,
                   help='problem file: {"problem": {...}} (and "metric": {...} for --method metric)')
    p.add_argument("--threshold", type=float, default=DEFAULT_THRESHOLD,
                   help="SimQ must exceed this (default %(default)s)")
    p.add_argument("--matching", choices=MATCHINGS, default="best",
                   help="pair objects by the best assignment or by index (default %(default)s)")
    p.add_argument("--top", type=int, default=DEFAULT_TOP,
                   help="candidates in the ranking (default %(default)s)")
    p.add_argument("--method", choices=("qcbr", "metric"), default="qcbr",
                   help="Q-CBR, or the metric baseline of Ros et al. (default %(default)s)")
    p.add_argument("--cost-threshold", type=float, default=COST_THRESHOLD_M,
                   help="metric: adaptation cost limit in metres (default %(default)s)")
    p.add_argument("--clearance", type=float, default=CLEARANCE_M,
                   help="metric: free-path clearance in metres (default %(default)s)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    cb = load_casebase(args.casebase)
    pf = load_problem(args.problem)
    if args.method == "metric":
        if pf.metric is None:
            raise QcbrError(f"{args.problem}: --method metric needs a \"metric\" scene beside "
                            f"the problem")
        m = MetricRetriever(cb, args.cost_threshold, args.clearance, args.top).retrieve(pf.metric)
        out = {"case": m.case.id, "fallback": m.fallback, "sim": m.sim, "cost_m": m.cost_m,
               "assignment": None if m.teammates is None else {"teammates": list(m.teammates)},
               "ranking": msgspec.to_builtins(m.ranking),
               "solution": msgspec.to_builtins(m.case.solution)}
        human = (f"case {m.case.id} (reactive fallback)" if m.fallback else
                 f"case {m.case.id}: similarity {m.sim:.4f}, cost {m.cost_m:.3f} m")
    else:
        r = Retriever(cb, args.threshold, args.matching, args.top).retrieve(pf.problem)
        out = r.to_builtins()
        human = (f"case {r.case.id} (reactive fallback: no case with SimQ > {args.threshold})"
                 if r.fallback else
                 f"case {r.case.id}: SimQ {r.sim:.4f}, DistQ {r.dist}, CostQ {r.cost}, "
                 f"teammates {list(r.assignment.teammates)}, opponents {list(r.assignment.opponents)}")
        human += "".join(f"\n  {i + 1}. {c.id}  SimQ {c.sim:.4f}  DistQ {c.dist}  CostQ {c.cost}"
                         for i, c in enumerate(r.ranking))
    emit(out, args.json, human)
    return 0
