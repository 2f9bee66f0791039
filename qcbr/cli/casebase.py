"""``qcbr casebase validate|stats|mirror|generate``: check, describe, augment and create case bases."""

from __future__ import annotations

import argparse
from collections import Counter
from itertools import groupby, permutations, product

import msgspec
import numpy as np

from qcbr.casebase_io import load_casebase, load_learned, save_casebase
from qcbr.cases import Case, CaseBase, Problem, reordered
from qcbr.cli.output import emit
from qcbr.credit import SHOT_WEIGHT
from qcbr.errors import QcbrError
from qcbr.generate import generate_casebase
from qcbr.learned_stats import learning_summary
from qcbr.mirror import augment


def _fraction(text: str) -> float:
    """An argparse type: a number in [0, 1]."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {text!r}") from None
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {text!r}")
    return value


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("casebase", help="validate, describe, mirror or generate a case base")
    cmds = p.add_subparsers(dest="action", required=True, metavar="ACTION")

    v = cmds.add_parser("validate", help="check a case-base file (exit code 2 if it is bad)")
    v.add_argument("file")
    v.add_argument("--json", action="store_true", help="print JSON")
    v.set_defaults(handler=validate)

    s = cmds.add_parser("stats", help="how many cases of which shape, labels and actions, "
                                      "which cases share a problem, and what a learned base learned")
    s.add_argument("file")
    s.add_argument("--json", action="store_true", help="print JSON")
    s.add_argument("--shot-weight", type=_fraction, default=SHOT_WEIGHT, metavar="W",
                   help="what a shot on target that did not score counts for in utilities, as the "
                        f"learning policy's shot_weight (default {SHOT_WEIGHT})")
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


#: How many conflicts the human form of ``stats`` lists.
SHOWN_CONFLICTS = 10


def stats(args: argparse.Namespace) -> int:
    """Describe the case base: shapes, distance classes, actions and conflicts (see
    :func:`conflicts`); the human form lists at most :data:`SHOWN_CONFLICTS` conflicts. A file
    with records (``qcbr-casebase/2``) also gets a ``learning`` part (see
    :func:`~qcbr.learned_stats.learning_summary`)."""
    lb = load_learned(args.file)
    cb = lb.cases
    shapes = Counter(f"{c.problem.shape[0]}x{c.problem.shape[1]}" for c in cb.cases)
    distances = Counter(name.split(",")[1] for c in cb.cases
                        for name in (*c.problem.teammates, c.problem.ball, *c.problem.opponents))
    actions = Counter(a.__struct_config__.tag for c in cb.cases
                      for acts in (c.solution.coordinator, *c.solution.teammates) for a in acts)
    same, clashes = conflicts(cb)
    out = {
        "file": args.file,
        "cases": len(cb),
        "shapes": dict(sorted(shapes.items())),
        "with_metric": sum(c.metric is not None for c in cb.cases),
        "distance_classes": dict(distances.most_common()),
        "actions": dict(actions.most_common()),
        "same_problem_groups": same,
        "conflicts": clashes,
        "conflicting_cases": sum(len(g["cases"]) for g in clashes),
    }
    human = "\n".join([
        f"{args.file}: {len(cb)} cases, {out['with_metric']} with a metric part",
        "shapes (teammates x opponents): " + ", ".join(f"{k}: {n}" for k, n in out["shapes"].items()),
        "distance classes: " + ", ".join(f"{k}: {n}" for k, n in out["distance_classes"].items()),
        "actions: " + ", ".join(f"{k}: {n}" for k, n in out["actions"].items()),
        f"conflicts: {len(clashes)} problems with different solutions ({out['conflicting_cases']} "
        f"cases); {same} groups of cases share a problem",
        *(_conflict_line(g) for g in clashes[:SHOWN_CONFLICTS]),
        *([f"... {len(clashes) - SHOWN_CONFLICTS} more"] if len(clashes) > SHOWN_CONFLICTS else []),
    ])
    if lb.records or lb.reactive is not None:
        out["learning"] = learning_summary(lb, args.shot_weight)
        human = "\n".join([human, *_learning_lines(out["learning"])])
    emit(out, args.json, human)
    return 0


def _learning_lines(summary: dict) -> list[str]:
    """The human form of :func:`~qcbr.learned_stats.learning_summary`."""
    def q(values: dict, digits: int) -> str:
        return " ".join(f"{k} {v:.{digits}f}" for k, v in values.items())

    def case(r: dict) -> str:
        counts = ", ".join(f"{k} {r[k]}" for k in ("goal", "shot", "lost", "out", "blocked", "timeout")
                           if r[k])
        where = f" in {r['contexts']} contexts" if r["contexts"] else ""
        return (f"  {r['id']} ({r['origin']}, age {r['age']}): {r['uses']} uses ({counts}){where}, "
                f"utility {r['utility']:.3f}")

    def reactive(r: dict) -> str:  # a record with no origin or age of its own
        return case(r).split(": ", 1)[1] if r["uses"] else "never played"

    s = summary
    return [
        f"learning: step {s['step']}, {s['plays']} plays credited to {s['credited']} cases; "
        f"{s['forgotten']} cases forgotten, {s['evicted']} evicted by the bound"
        + (f"; credit in {s['contexts']} scene contexts" if s["contexts"] else ""),
        "origins: " + ", ".join(f"{k}: {n}" for k, n in s["origins"].items()),
        "utility (Wilson lower bound): " + q(s["utility"], 3),
        "age (learning steps): " + q(s["age"], 0),
        "most used:", *(map(case, s["most_used"]) if s["most_used"] else ["  none"]),
        "most failing:", *(map(case, s["most_failing"]) if s["most_failing"] else ["  none"]),
        *([f"the reactive play (competes in the ranking): {reactive(s['reactive'])}"] if s["reactive"] else []),
    ]


def conflicts(cb: CaseBase) -> tuple[int, list[dict]]:
    """``(same_problem_groups, conflicts)`` of a case base.

    Cases share a problem when they have the same ball label and the same teammate and opponent
    labels, each compared as a multiset: retrieval pairs objects by the best assignment, so it
    cannot tell their order apart. ``same_problem_groups`` counts the groups of two or more such
    cases, whatever their solutions. A conflict is such a group whose cases have more than one
    distinct solution, compared by :func:`solution_key` (the same plan up to the order of the
    teammates is one solution). Each conflict is ``{"problem", "cases", "solutions"}``: the problem
    with sorted teammates and opponents, the ids in case-base order, the number of distinct
    solutions. Groups come in the order of their first case.
    """
    groups: dict[tuple, list[Case]] = {}
    for case in cb.cases:
        groups.setdefault(problem_key(case.problem), []).append(case)
    shared = [(key, cases) for key, cases in groups.items() if len(cases) > 1]
    clashes = []
    for (ball, mates, opps), cases in shared:
        n = len({solution_key(c) for c in cases})
        if n > 1:
            problem = {"teammates": list(mates), "ball": ball, "opponents": list(opps)}
            clashes.append({"problem": problem, "cases": [c.id for c in cases], "solutions": n})
    return len(shared), clashes


def problem_key(problem: Problem) -> tuple[str, tuple[str, ...], tuple[str, ...]]:
    """``(ball, sorted teammates, sorted opponents)``: equal exactly when retrieval cannot tell
    the two problems apart."""
    return problem.ball, tuple(sorted(problem.teammates)), tuple(sorted(problem.opponents))


def solution_key(case: Case) -> bytes:
    """The case's solution, msgspec-encoded, in the teammate order of :func:`problem_key`.

    Teammate action lists follow ``problem.teammates`` and passes name teammates by their place
    there, so the solution is rewritten for the teammates sorted by label: the action lists are
    reordered and every ``teammateK`` receiver renumbered. Teammates with the same label can be
    sorted in several ways; the key is the smallest encoding over them. So two cases of the same
    problem have the same key exactly when one's plan is the other's with its teammates (and
    their action lists and passes) permuted between equal labels. Opponents are never named by
    place, so their order does not matter.
    """
    return min(msgspec.json.encode(reordered(case.solution, order))
               for order in _sorting_orders(case.problem.teammates))


def _sorting_orders(labels: tuple[str, ...]) -> list[tuple[int, ...]]:
    """Every ``order`` with ``[labels[i] for i in order]`` sorted (one unless labels repeat)."""
    by_label = sorted(range(len(labels)), key=labels.__getitem__)
    ties = [list(group) for _, group in groupby(by_label, key=labels.__getitem__)]
    return [sum(parts, ()) for parts in product(*(permutations(t) for t in ties))]


def _conflict_line(group: dict) -> str:
    """``ball f,c | teammates r,vf | opponents f,m lf,f: a, b (2 solutions)`` (``-``: none)."""
    p = group["problem"]
    return (f"ball {p['ball']} | teammates {' '.join(p['teammates']) or '-'} | "
            f"opponents {' '.join(p['opponents']) or '-'}: {', '.join(group['cases'])} "
            f"({group['solutions']} solutions)")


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
