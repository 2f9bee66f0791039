"""``qcbr casebase validate|stats|mirror|generate``: check, describe, augment and create case bases."""

from __future__ import annotations

import argparse
from collections import Counter

import numpy as np

from qcbr.casebase_io import load_casebase, save_casebase
from qcbr.cli.output import emit
from qcbr.errors import QcbrError
from qcbr.generate import generate_casebase
from qcbr.mirror import augment


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("casebase", help="validate, describe, mirror or generate a case base")
    cmds = p.add_subparsers(dest="action", required=True, metavar="ACTION")

    v = cmds.add_parser("validate", help="check a case-base file (exit code 2 if it is bad)")
    v.add_argument("file")
    v.add_argument("--json", action="store_true", help="print JSON")
    v.set_defaults(handler=validate)

    s = cmds.add_parser("stats", help="how many cases of which shape, labels and actions")
    s.add_argument("file")
    s.add_argument("--json", action="store_true", help="print JSON")
    s.set_defaults(handler=stats)

    m = cmds.add_parser("mirror", help="write the case base followed by its left-right mirror")
    m.add_argument("file")
    m.add_argument("--out", required=True, help="the file to write (atomically)")
    m.add_argument("--json", action="store_true", help="print JSON")
    m.set_defaults(handler=mirror)

    g = cmds.add_parser("generate", help="write a seeded synthetic case base")
    g.add_argument("--size", type=int, required=True, help="number of cases")
    g.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    g.add_argument("--teammates", type=int, default=1, help="teammates per case (default 1)")
    g.add_argument("--opponents", type=int, default=2, help="opponents per case (default 2)")
    g.add_argument("--out", required=True, help="the file to write (atomically)")
    g.add_argument("--json", action="store_true", help="print JSON")
    g.set_defaults(handler=generate)


def validate(args: argparse.Namespace) -> int:
    cb = load_casebase(args.file)
    emit({"file": args.file, "valid": True, "cases": len(cb)}, args.json,
         f"{args.file}: valid, {len(cb)} cases")
    return 0


def stats(args: argparse.Namespace) -> int:
    cb = load_casebase(args.file)
    shapes = Counter(f"{c.problem.shape[0]}x{c.problem.shape[1]}" for c in cb.cases)
    distances = Counter(name.split(",")[1] for c in cb.cases
                        for name in (*c.problem.teammates, c.problem.ball, *c.problem.opponents))
    actions = Counter(a.__struct_config__.tag for c in cb.cases
                      for acts in (c.solution.coordinator, *c.solution.teammates) for a in acts)
    out = {
        "file": args.file,
        "cases": len(cb),
        "shapes": dict(sorted(shapes.items())),
        "with_metric": sum(c.metric is not None for c in cb.cases),
        "distance_classes": dict(distances.most_common()),
        "actions": dict(actions.most_common()),
    }
    human = "\n".join([
        f"{args.file}: {len(cb)} cases, {out['with_metric']} with a metric part",
        "shapes (teammates x opponents): " + ", ".join(f"{k}: {n}" for k, n in out["shapes"].items()),
        "distance classes: " + ", ".join(f"{k}: {n}" for k, n in out["distance_classes"].items()),
        "actions: " + ", ".join(f"{k}: {n}" for k, n in out["actions"].items()),
    ])
    emit(out, args.json, human)
    return 0


def mirror(args: argparse.Namespace) -> int:
    cb = load_casebase(args.file)
    out = augment(cb)
    save_casebase(out, args.out)
    emit({"file": args.file, "out": args.out, "cases": len(cb), "written": len(out)}, args.json,
         f"{args.out}: {len(out)} cases ({len(cb)} and their mirror images)")
    return 0


def generate(args: argparse.Namespace) -> int:
    if args.size < 1:
        raise QcbrError(f"--size must be at least 1, got {args.size}")
    for name in ("teammates", "opponents"):
        if not 0 <= getattr(args, name) <= 4:
            raise QcbrError(f"--{name} must be in 0..4, got {getattr(args, name)}")
    cb = generate_casebase(args.size, np.random.default_rng(args.seed), args.teammates,
                           args.opponents)
    save_casebase(cb, args.out)
    emit({"out": args.out, "cases": len(cb), "seed": args.seed}, args.json,
         f"{args.out}: {len(cb)} generated cases (seed {args.seed})")
    return 0
