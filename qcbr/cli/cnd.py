"""``qcbr cnd``: the 49 labels and the CND shortest-path matrix."""

from __future__ import annotations

import argparse

from qcbr.cli.output import emit
from qcbr.cnd import CND_MAX_DIST, distance_matrix
from qcbr.eopra import LABELS


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("cnd", help="the conceptual-neighbourhood distance matrix of EOPRA_6")
    p.add_argument("--json", action="store_true", help="print JSON (the default form is JSON too)")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    emit({"labels": list(LABELS), "matrix": distance_matrix().tolist(), "max": CND_MAX_DIST}, True)
    return 0
