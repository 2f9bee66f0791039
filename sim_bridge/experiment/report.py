"""The experiment report: per scenario and strategy, goal rate with its 95 % Wilson interval,
outcome counts, censored median time to goal, retrieval time per decision and the
metric-to-qualitative retrieval speed ratio; written as ``report.md`` and ``report.json``."""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path
from typing import Iterable

from sim_bridge.experiment.results import TrialRecord
from sim_bridge.experiment.stats import censored_median, quantile, wilson_interval

OUTCOMES = ("goal", "out", "blocked", "timeout", "aborted")


def summarise(records: Iterable[TrialRecord]) -> dict:
    """The report as plain data: ``rows`` per (scenario, strategy, vision_noise, casebase_size)
    and ``speed_ratio`` per scenario (metric median retrieval time / qcbr median)."""
    groups: dict[tuple, list[TrialRecord]] = defaultdict(list)
    for r in records:
        groups[(r.scenario, r.strategy, r.vision_noise, r.casebase_size)].append(r)
    rows = []
    for (scenario, strategy, noise, size), recs in sorted(groups.items()):
        counted = [r for r in recs if r.outcome != "aborted"]
        goals = sum(r.outcome == "goal" for r in counted)
        lo, hi = wilson_interval(goals, len(counted))
        times = [x.time_us for r in counted for x in r.retrievals]
        rows.append({
            "scenario": scenario,
            "strategy": strategy,
            "vision_noise": noise,
            "casebase_size": size,
            "trials": len(counted),
            "goals": goals,
            "goal_rate": goals / len(counted) if counted else None,
            "ci95": [lo, hi],
            "outcomes": {o: sum(r.outcome == o for r in recs) for o in OUTCOMES},
            "time_to_goal_median_s": censored_median(
                [r.t_outcome_s for r in counted], [r.outcome == "goal" for r in counted]),
            "retrievals": len(times),
            "retrieval_us_median": quantile(times, 0.5),
            "retrieval_us_p95": quantile(times, 0.95),
        })
    ratios = {}
    for row in rows:
        if row["strategy"] != "qcbr" or not row["retrieval_us_median"]:
            continue
        twin = next((m for m in rows if m["strategy"] == "metric"
                     and (m["scenario"], m["vision_noise"], m["casebase_size"])
                     == (row["scenario"], row["vision_noise"], row["casebase_size"])), None)
        if twin and twin["retrieval_us_median"]:
            key = f'{row["scenario"]}@noise={row["vision_noise"]:g},cases={row["casebase_size"]}'
            ratios[key] = twin["retrieval_us_median"] / row["retrieval_us_median"]
    return {"rows": rows, "speed_ratio": ratios}


def _fmt(x: float | None, spec: str) -> str:
    return "–" if x is None else format(x, spec)


def table_lines(summary: dict) -> list[list[str]]:
    """Header and rows of the result table, as strings."""
    head = ["scenario", "strategy", "noise", "trials", "goal rate [95% CI]",
            "goal/out/blocked/timeout", "t goal median s", "retrieval µs median / p95"]
    out = [head]
    for r in summary["rows"]:
        o = r["outcomes"]
        out.append([
            r["scenario"], r["strategy"], f'{r["vision_noise"]:g}', str(r["trials"]),
            f'{_fmt(r["goal_rate"], ".2f")} [{r["ci95"][0]:.2f}, {r["ci95"][1]:.2f}]',
            f'{o["goal"]}/{o["out"]}/{o["blocked"]}/{o["timeout"]}',
            _fmt(r["time_to_goal_median_s"], ".1f"),
            f'{_fmt(r["retrieval_us_median"], ".1f")} / {_fmt(r["retrieval_us_p95"], ".1f")}',
        ])
    return out


def markdown(summary: dict) -> str:
    lines = table_lines(summary)
    md = ["| " + " | ".join(lines[0]) + " |", "|" + "---|" * len(lines[0])]
    md += ["| " + " | ".join(row) + " |" for row in lines[1:]]
    if summary["speed_ratio"]:
        md.append("")
        md.append("Retrieval speed ratio, metric median / qcbr median, in the running system:")
        md += [f"- {k}: {v:.1f}×" for k, v in summary["speed_ratio"].items()]
    return "\n".join(md) + "\n"


def write(summary: dict, folder: Path) -> None:
    """``report.md`` and ``report.json`` in the folder."""
    folder = Path(folder)
    (folder / "report.json").write_text(json.dumps(summary, indent=2) + "\n")
    (folder / "report.md").write_text(markdown(summary))


def print_table(summary: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    lines = table_lines(summary)
    table = Table(*lines[0], title="Q-CBR vs metric CBR vs reactive")
    for row in lines[1:]:
        table.add_row(*row)
    console = Console()
    console.print(table)
    for k, v in summary["speed_ratio"].items():
        console.print(f"retrieval speed ratio metric/qcbr {k}: {v:.1f}x")
