"""``qcbr relation X,Y,THETA X,Y[,THETA]``: the EOPRA_6 label (and OPRA_m relation) of a point."""

from __future__ import annotations

import argparse
import math
import re

from qcbr import eopra
from qcbr.cli.output import emit
from qcbr.errors import QcbrError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("relation", help="qualitative relation of a point seen from an oriented point")
    p.add_argument("observer", help="the reference oriented point X,Y,THETA (metres, radians)")
    p.add_argument("target", help="the other point X,Y, or X,Y,THETA for the full OPRA_m relation")
    p.add_argument("--m", type=int, default=eopra.M, help="OPRA granularity (default %(default)s)")
    p.add_argument("--delta", type=float, default=eopra.DELTA_M,
                   help="elevation delta in metres (default %(default)s)")
    p.add_argument("--json", action="store_true", help="print JSON")
    # Points are comma-separated numbers; one that starts with a minus sign (-0.5,-1.2,-2.1) is
    # a point, not an option: this command has no option that starts with a digit.
    p._negative_number_matcher = re.compile(r"^-\.?\d")
    p.set_defaults(handler=run)


def parse_point(text: str, what: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) not in (2, 3) or not all(math.isfinite(v) for v in values):
        raise QcbrError(f"{what} must be X,Y or X,Y,THETA with finite numbers, got {text!r}")
    return values


def run(args: argparse.Namespace) -> int:
    observer = parse_point(args.observer, "observer")
    target = parse_point(args.target, "target")
    if len(observer) != 3:
        raise QcbrError(f"observer needs a heading: X,Y,THETA, got {args.observer!r}")
    name = eopra.label(observer, target[:2], args.delta)
    parts = eopra.parse_label(name)
    out: dict = {"label": name, "region": parts[0] if parts else None,
                 "distance": parts[1] if parts else None}
    if parts:
        bearing = math.atan2(target[1] - observer[1], target[0] - observer[0]) - observer[2]
        out["sector"] = eopra.sector(bearing, args.m)
    if len(target) == 3:
        out["opra"] = eopra.relation(observer, target, args.m)
    human = f"{name}" + (f"  sector {out['sector']}" if "sector" in out else "")
    human += f"  OPRA_{args.m} {out['opra']}" if "opra" in out else ""
    emit(out, args.json, human)
    return 0
