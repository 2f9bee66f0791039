"""What a learned case base has learned, for ``qcbr casebase stats``: origins, utility, age, and the
cases used most and failing most."""

from __future__ import annotations

import numpy as np

from qcbr.credit import ORIGINS, OUTCOMES, SHOT_WEIGHT, wilson, utility
from qcbr.learned import LearnedCaseBase

#: How many cases the most-used and most-failing lists name.
SHOWN_CASES = 5
QUANTILES = {"min": 0.0, "q25": 0.25, "median": 0.5, "q75": 0.75, "max": 1.0}


def quantiles(values: list[float]) -> dict[str, float]:
    """Minimum, quartiles and maximum (linear interpolation); all 0.0 for no values."""
    if not values:
        return {name: 0.0 for name in QUANTILES}
    q = np.quantile(np.asarray(values, dtype=float), list(QUANTILES.values()))
    return {name: float(v) for name, v in zip(QUANTILES, q)}


def learning_summary(base: LearnedCaseBase, shot_weight: float = SHOT_WEIGHT) -> dict:
    """``{"step", "plays", "credited", "forgotten", "evicted", "contexts", "origins", "utility",
    "age", "most_used", "most_failing", "reactive"}``.

    ``plays`` and ``credited`` are over the cases the base holds now; ``forgotten`` and
    ``evicted`` count the cases maintenance deleted (failing; over the bound); ``contexts`` how
    many scene contexts hold credit (credit in context, docs/learning.md §3; each row names how
    many of them its case was played in). ``origins`` counts every case (a case without a record is authored); ``utility`` and ``age``
    are quantiles over every case. ``most_used`` are the :data:`SHOWN_CASES` cases with the most
    plays (ties in case-base order); ``most_failing`` those with a failed play, the lowest Wilson
    upper bound of the success rate first (the surest failures), then the most plays. A shot on
    target counts ``shot_weight`` of a goal in utilities and bounds, as the learning policy's
    ``shot_weight`` does. ``reactive`` is the row of the reactive play's own record when the base
    keeps one (the reactive play competes in the ranking), else None; it is in none of the rest.
    """
    cases = base.cases.cases
    records = [base.record(c.id) for c in cases]
    rows = [_row(c.id, rec, base.step - rec.created, shot_weight) for c, rec in zip(cases, records)]
    used = [r for r in rows if r["uses"]]
    failed = [r for r in used if r["uses"] > r["goal"] + r["shot"]]
    return {
        "step": base.step,
        "plays": sum(r["uses"] for r in rows),
        "credited": len(used),
        "forgotten": base.forgotten,
        "evicted": base.evicted,
        "contexts": len({held.context for rec in records for held in rec.contexts}),
        "origins": {o: sum(rec.origin == o for rec in records) for o in ORIGINS},
        "utility": quantiles([r["utility"] for r in rows]),
        "age": quantiles([float(r["age"]) for r in rows]),
        "most_used": sorted(used, key=lambda r: -r["uses"])[:SHOWN_CASES],
        "most_failing": sorted(failed, key=lambda r: (r["upper"], -r["uses"]))[:SHOWN_CASES],
        "reactive": None if base.reactive is None else _row("reactive", base.reactive, base.step, shot_weight),
    }


def _row(case_id: str, rec, age: int, shot_weight: float) -> dict:
    c = rec.credit
    return {"id": case_id, "origin": rec.origin, "age": age, "uses": c.uses, "contexts": len(rec.contexts),
            "utility": utility(c, shot_weight), "upper": wilson(c.successes_at(shot_weight), c.uses)[1],
            **{name: getattr(c, name) for name in OUTCOMES}}
