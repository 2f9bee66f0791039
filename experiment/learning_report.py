"""What ``cross experiment --learn`` adds to the report: the learning curve (goal rate on the
held-out evaluation seed against training trials, per strategy, with 95 % Wilson intervals) and
the final case bases (cases, their origin, what was forgotten, utility quantiles)."""

from __future__ import annotations

from pathlib import Path

from experiment.results import TrialRecord
from experiment.stats import quantile, wilson_interval


def names(cells: dict[str, tuple[str, int]]) -> dict[str, str]:
    """The report's name of each evaluation cell: ``qcbr@learned-500``, or the strategy itself
    for its start (nothing learned)."""
    return {cell: strategy if done == 0 else f"{strategy}@learned-{done}" for cell, (strategy, done) in cells.items()}


def curve(records: list[TrialRecord], cells: dict[str, tuple[str, int]]) -> list[dict]:
    """One point per evaluation cell, every scene pooled, in training order per strategy."""
    points = []
    for cell, (strategy, done) in cells.items():
        mine = [r for r in records if r.strategy == cell]
        goals = sum(r.outcome == "goal" for r in mine)
        points.append({"strategy": strategy, "training_trials": done, "trials": len(mine), "goals": goals,
                       "goal_rate": goals / len(mine) if mine else None, "ci95": list(wilson_interval(goals, len(mine)))})
    return sorted(points, key=lambda p: (p["strategy"], p["training_trials"]))


def final_bases(folders: dict[str, Path]) -> list[dict]:
    """Per strategy and robot, the case base of its newest snapshot: how many cases, by origin,
    how many maintenance deleted (forgotten, or evicted to keep the bound: the base's own
    counts, so right whatever the stream started from), and utility quantiles (a shot weighted as
    the stream's ``learning.policy.shot_weight`` says)."""
    from experiment.strategy_cells import parse_strategy, team_params_of
    from qcbr.casebase_io import load_learned
    from qcbr.credit import SHOT_WEIGHT, utility

    rows = []
    for strategy, folder in folders.items():
        learning = team_params_of(parse_strategy(strategy)[1]).get("learning", {})
        shot_weight = float(learning.get("policy.shot_weight", SHOT_WEIGHT))
        snapshots = sorted(p for p in (folder / "snapshots").glob("[0-9]*") if p.is_dir())
        if not snapshots:
            continue
        for path in sorted(snapshots[-1].glob("*.json")):
            base = load_learned(str(path))
            origins = {"authored": 0, "retained": 0, "merged": 0}
            for case in base.cases.cases:
                record = base.records.get(case.id)
                origins[record.origin if record else "authored"] += 1
            utilities = [utility(base.records[c.id].credit, shot_weight) if c.id in base.records else 0.0
                         for c in base.cases.cases]
            rows.append({"strategy": strategy, "robot": path.stem, "training_trials": int(snapshots[-1].name),
                         "cases": len(base.cases.cases), **origins,
                         "forgotten": base.forgotten + base.evicted,
                         "utility_q": [quantile(utilities, q) for q in (0.1, 0.5, 0.9)]})
    return rows


def tables(learning: dict) -> list[tuple[str, list[str], list[list[str]]]]:
    """The report's tables of a learning run."""
    def rate(p: dict) -> str:
        if p["goal_rate"] is None:
            return "-"
        return f'{p["goal_rate"]:.2f} [{p["ci95"][0]:.2f}, {p["ci95"][1]:.2f}] ({p["trials"]})'

    out = [("Learning curve (held-out evaluation seed, every scene pooled)",
            ["strategy", "training trials", "goal rate [95 % CI] (trials)"],
            [[p["strategy"], str(p["training_trials"]), rate(p)] for p in learning["curve"]])]
    if learning.get("bases"):
        def q(values) -> str:
            return " / ".join("-" if v is None else f"{v:.2f}" for v in values)

        out.append(("Final case bases", ["strategy", "robot", "after", "cases", "authored", "retained", "merged",
                                         "forgotten", "utility p10 / p50 / p90"],
                    [[b["strategy"], b["robot"], str(b["training_trials"]), str(b["cases"]), str(b["authored"]),
                      str(b["retained"]), str(b["merged"]), str(b["forgotten"]), q(b["utility_q"])]
                     for b in learning["bases"]]))
    return out
