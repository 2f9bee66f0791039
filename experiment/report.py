"""The experiment report: per scenario and strategy, goal rate with its 95 % Wilson interval,
outcome counts, censored median time to goal, retrieval time per decision and the
metric-to-qualitative retrieval speed ratio; the attackers' perception errors against the truth
(:mod:`experiment.perception`); the same pooled over the training scenes and over
the test scenes (a scenario's ``group``), which are never used to tune anything; paired
comparisons of the strategies on the same trials (exact McNemar), per scenario and per group;
which cases each strategy retrieved and adopted, and the goal rate of the trials that adopted
each; the noise study and the case-base-size study when the grid has them; written as
``report.md`` and ``report.json`` and printed as tables.

Pairs: every two of ``qcbr``, ``qcbr-paper``, ``metric`` and ``reactive``, and each variant
(``NAME:KEY=VALUE``, an ablation cell) against its strategy ``NAME``."""

from __future__ import annotations

import json
import math
import re
from collections import defaultdict
from functools import lru_cache
from pathlib import Path
from typing import Iterable

from experiment.perception import cell_perception
from experiment.perception import table as perception_table
from experiment.results import TrialRecord, scene_of
from experiment.stats import censored_median, mcnemar_exact, quantile, wilson_interval

OUTCOMES = ("goal", "out", "blocked", "timeout", "aborted")
STRATEGIES = ("qcbr", "qcbr-paper", "metric", "reactive")


def pairs_of(strategies: Iterable[str]) -> list[tuple[str, str]]:
    """The pairs compared among ``strategies`` (see the module docstring), in a fixed order."""
    present = set(strategies)
    base = [s for s in STRATEGIES if s in present]
    out = [(a, b) for i, a in enumerate(base) for b in base[i + 1:]]
    return out + [(v, base_of(v)) for v in sorted(present - set(STRATEGIES)) if base_of(v) in present]


def base_of(cell: str) -> str:
    """The strategy a variant cell varies: ``qcbr:frame=body`` and ``qcbr@learned-500`` are ``qcbr``."""
    return re.split("[:@]", cell, maxsplit=1)[0]


def _conditions(scene: str) -> str:
    """What a scene's name adds to its scenario's: ``@profile`` and ``+roles``, or ""."""
    return scene[len(re.match(r"[^@+]*", scene).group()):]


@lru_cache(maxsize=None)
def group_of(scene: str) -> str:
    """The group of a scene (:func:`~experiment.results.scene_of`), ``training`` or ``test`` (a
    scenario that no longer loads: ``test``), with the scene's profile and role parameters."""
    from sim_bridge.scenario import ScenarioError, load_scenario

    conditions = _conditions(scene)
    try:
        group = load_scenario(scene[:len(scene) - len(conditions)]).group
    except ScenarioError:
        group = "test"
    return group + conditions


def summarise(records: Iterable[TrialRecord]) -> dict:
    """The report as plain data: ``rows`` per (scenario, strategy, vision_noise, casebase_size),
    ``groups`` the same pooled per scenario group, ``speed_ratio`` per scenario (metric median
    retrieval time / qcbr median), ``paired`` per scenario, ``paired_groups`` per group and
    ``paired_all`` over every scene (when there are several), and ``case_usage``."""
    records = list(records)
    rows = _rows(records, scene_of)
    for row in rows:
        row["group"] = group_of(row["scenario"])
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
    groups = [dict(row, group=row.pop("scenario")) for row in _rows(records, lambda r: group_of(scene_of(r)))]
    return {"rows": rows, "groups": groups, "speed_ratio": ratios, "paired": paired(records),
            "paired_groups": paired(records, lambda r: group_of(scene_of(r))),
            "paired_all": paired(records, lambda r: "all scenes" + _conditions(scene_of(r)))
            if len({r.scenario for r in records}) > 1 else [],
            "case_usage": case_usage(records)}


def _rows(records: list[TrialRecord], place) -> list[dict]:
    """One row per (``place(record)``, strategy, vision noise, case-base size)."""
    groups: dict[tuple, list[TrialRecord]] = defaultdict(list)
    for r in records:
        groups[(place(r), r.strategy, r.vision_noise, r.casebase_size)].append(r)
    rows = []
    for (scenario, strategy, noise, size), recs in sorted(groups.items()):
        counted = [r for r in recs if r.outcome != "aborted"]
        goals = sum(r.outcome == "goal" for r in counted)
        lo, hi = wilson_interval(goals, len(counted))
        times = [x.time_us for r in counted for x in r.retrievals]
        cpu = [x.cpu_us for r in counted for x in r.retrievals if x.cpu_us > 0]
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
            # A trial that ended otherwise never scores: censored beyond every goal time.
            "time_to_goal_median_s": censored_median(
                [r.t_outcome_s if r.outcome == "goal" else math.inf for r in counted],
                [r.outcome == "goal" for r in counted]),
            "retrievals": len(times),
            "retrieval_us_median": quantile(times, 0.5),
            "retrieval_us_p95": quantile(times, 0.95),
            "retrieval_cpu_us_median": quantile(cpu, 0.5),
            "single_process": _mode(recs),
            "deadline_misses": sum(r.deadline_misses for r in counted),
            "errors": cell_perception(counted),
        })
    return rows


def case_usage(records: Iterable[TrialRecord]) -> list[dict]:
    """Per scenario, strategy, noise, case-base size and case: how often it was retrieved and
    adopted, in how many trials it was adopted, and how many of those trials ended in a goal."""
    usage: dict[tuple, dict] = {}
    for r in records:
        if r.outcome == "aborted":
            continue
        adopted_here = set()
        for x in r.retrievals:
            entry = usage.setdefault((scene_of(r), r.strategy, r.vision_noise, r.casebase_size, x.case),
                                     {"retrieved": 0, "adopted": 0, "trials_adopted": 0, "goals": 0})
            entry["retrieved"] += 1
            entry["adopted"] += x.adopted
            if x.adopted and x.case not in adopted_here:
                adopted_here.add(x.case)
                entry["trials_adopted"] += 1
                entry["goals"] += r.outcome == "goal"
    return [{"scenario": k[0], "strategy": k[1], "vision_noise": k[2], "casebase_size": k[3], "case": k[4], **v,
             "goal_rate_adopted": v["goals"] / v["trials_adopted"] if v["trials_adopted"] else None}
            for k, v in sorted(usage.items(), key=lambda kv: (kv[0][:4], -kv[1]["adopted"], -kv[1]["retrieved"], kv[0][4]))]


def _mode(recs: list[TrialRecord]) -> bool | str:
    modes = {r.single_process for r in recs}
    return modes.pop() if len(modes) == 1 else "mixed"


def paired(records: Iterable[TrialRecord], place=scene_of) -> list[dict]:
    """For each pair of strategies (:func:`pairs_of`) and each (``place``, noise, case-base size),
    the trials both played (same scene — scenario and perception profile —, seed and trial number: the same start and noise
    draws), how many each alone scored, and the exact McNemar p-value of the difference.
    ``place`` is the scenario, or its group to pool the scenarios of a group."""
    goal: dict[tuple, dict[str, bool]] = defaultdict(dict)
    where: dict[str, str] = {}
    for r in records:
        if r.outcome != "aborted":
            goal[(scene_of(r), r.vision_noise, r.casebase_size, r.seed, r.trial)][r.strategy] = r.outcome == "goal"
            where[scene_of(r)] = place(r)
    # The reactive agent runs at the smallest case-base size only; it pairs with every size.
    smallest = {}
    for (scenario, noise, size, _, _), by in goal.items():
        if "reactive" in by:
            smallest[(scenario, noise)] = min(size, smallest.get((scenario, noise), size))
    out = []
    cells = sorted({(where[k[0]], k[1], k[2]) for k in goal})
    for spot, noise, size in cells:
        present = {s for k, by in goal.items() if (where[k[0]], k[1]) == (spot, noise) for s in by}
        for first, second in pairs_of(present):
            both = only_first = only_second = pairs = 0
            for (sc, ns, sz, seed, trial), by in goal.items():
                if (where[sc], ns, sz) != (spot, noise, size) or first not in by:
                    continue
                other = by.get(second)
                if other is None and second == "reactive" and (sc, noise) in smallest:
                    other = goal.get((sc, ns, smallest[(sc, noise)], seed, trial), {}).get(second)
                if other is None:
                    continue
                pairs += 1
                both += by[first] and other
                only_first += by[first] and not other
                only_second += other and not by[first]
            if pairs:
                out.append({"scenario": spot, "vision_noise": noise, "casebase_size": size,
                            "first": first, "second": second, "pairs": pairs, "both_scored": both,
                            "only_first_scored": only_first, "only_second_scored": only_second,
                            "p_value": mcnemar_exact(only_first, only_second)})
    return out


def _fmt(x: float | None, spec: str) -> str:
    return "–" if x is None else format(x, spec)


def _rate(row: dict) -> str:
    return f'{_fmt(row["goal_rate"], ".2f")} [{row["ci95"][0]:.2f}, {row["ci95"][1]:.2f}]'


def tables(summary: dict) -> list[tuple[str, list[str], list[list[str]]]]:
    """The report's tables as (title, header, rows) of strings: the results, the paired
    comparisons, and when the grid varies them, goal rate against vision noise and retrieval
    time against case-base size."""
    rows = summary["rows"]
    main = []
    for r in rows:
        o = r["outcomes"]
        mode = {True: "single", False: "multi"}.get(r["single_process"], "mixed")
        main.append([
            r["scenario"], r["strategy"], f'{r["vision_noise"]:g}', str(r["casebase_size"]), mode,
            str(r["trials"]), _rate(r), f'{o["goal"]}/{o["out"]}/{o["blocked"]}/{o["timeout"]}',
            _fmt(r["time_to_goal_median_s"], ".1f"),
            f'{_fmt(r["retrieval_us_median"], ".0f")} / {_fmt(r["retrieval_us_p95"], ".0f")}',
            str(r["retrievals"]),
        ])
    out = [_headline(summary)] if len({r["scenario"] for r in rows}) > 1 else []
    out.append(("Results per scenario and strategy",
                ["scenario", "strategy", "noise", "cases", "processes", "trials", "goal rate [95% CI]",
                 "goal/out/blocked/timeout", "t goal median s", "retrieval µs median / p95", "retrievals"],
                main))
    if (errors := perception_table(rows)) is not None:
        out.append(errors)
    if summary.get("groups"):
        out.append(("Pooled per group of scenes (test scenes are never used to tune)",
                    ["group", "strategy", "noise", "cases", "trials", "goal rate [95% CI]", "goal/out/blocked/timeout"],
                    [[g["group"], g["strategy"], f'{g["vision_noise"]:g}', str(g["casebase_size"]), str(g["trials"]),
                      _rate(g), "/".join(str(g["outcomes"][o]) for o in OUTCOMES[:4])] for g in summary["groups"]]))
    for key, title, place in (("paired", "Paired on the same trials (exact McNemar)", "scenario"),
                              ("paired_groups", "Paired on the same trials, pooled per group (exact McNemar)", "group"),
                              ("paired_all", "Paired on the same trials, pooled over every scene (exact McNemar)", "scenes")):
        if summary.get(key):
            out.append((title, [place, "noise", "cases", "pair", "trials", "both scored", "only first", "only second", "p"],
                        [[p["scenario"], f'{p["vision_noise"]:g}', str(p["casebase_size"]), f'{p["first"]} vs {p["second"]}',
                          str(p["pairs"]), str(p["both_scored"]), str(p["only_first_scored"]),
                          str(p["only_second_scored"]), f'{p["p_value"]:.3f}'] for p in summary[key]]))
    noises = sorted({r["vision_noise"] for r in rows})
    if len(noises) > 1:
        lines = []
        for scenario, strategy, size in sorted({(r["scenario"], r["strategy"], r["casebase_size"]) for r in rows}):
            at = {r["vision_noise"]: r for r in rows if (r["scenario"], r["strategy"], r["casebase_size"])
                  == (scenario, strategy, size)}
            lines.append([scenario, strategy, str(size)] + [_rate(at[n]) if n in at else "–" for n in noises])
        out.append(("Goal rate [95% CI] against vision noise", ["scenario", "strategy", "cases"]
                    + [f"noise {n:g}" for n in noises], lines))
    sizes = sorted({r["casebase_size"] for r in rows if r["retrieval_us_median"] is not None})
    if len(sizes) > 1:
        lines = []
        for scenario, strategy, noise in sorted({(r["scenario"], r["strategy"], r["vision_noise"]) for r in rows
                                                 if r["retrieval_us_median"] is not None}):
            at = {r["casebase_size"]: r for r in rows
                  if (r["scenario"], r["strategy"], r["vision_noise"]) == (scenario, strategy, noise)}
            lines.append([scenario, strategy, f"{noise:g}"] + [
                _fmt(at[n]["retrieval_us_median"], ".0f") if n in at else "–" for n in sizes])
        out.append(("Retrieval µs (median) against case-base size", ["scenario", "strategy", "noise"]
                    + [f"{n} cases" for n in sizes], lines))
    if summary.get("case_usage"):
        out.append(("Case usage: the cases adopted most, per scenario and strategy", [
            "scenario", "strategy", "noise", "cases", "case", "retrieved", "adopted", "trials adopting",
            "goal rate of those"], [
            [u["scenario"], u["strategy"], f'{u["vision_noise"]:g}', str(u["casebase_size"]), u["case"],
             str(u["retrieved"]), str(u["adopted"]), str(u["trials_adopted"]), _fmt(u["goal_rate_adopted"], ".2f")]
            for u in _most_adopted(summary["case_usage"])]))
    if summary.get("learning"):
        from experiment.learning_report import tables as learning_tables

        out += learning_tables(summary["learning"])
    return out


def _headline(summary: dict) -> tuple[str, list[str], list[list[str]]]:
    """Goal rate [95% CI] per scene (then per group) of the four strategies, at the grid's first
    noise level and case-base size (variants are in the paired tables)."""
    noise = min(r["vision_noise"] for r in summary["rows"])
    size = min(r["casebase_size"] for r in summary["rows"])

    def at(rows, place):
        return {(r[place], r["strategy"]): r for r in rows if (r["vision_noise"], r["casebase_size"]) == (noise, size)
                or (r["strategy"] == "reactive" and r["vision_noise"] == noise)}

    present = {r["strategy"] for r in summary["rows"]}
    strategies = [s for s in STRATEGIES if s in present]
    by_scene, by_group = at(summary["rows"], "scenario"), at(summary["groups"], "group")
    lines = []
    # clean first, then each profile; within one, the training scenes first
    scenes = sorted({r["scenario"] for r in summary["rows"]},
                    key=lambda s: (_conditions(s), not group_of(s).startswith("training"), s))
    groups = sorted({r["group"] for r in summary["groups"]},
                    key=lambda g: (_conditions(g), not g.startswith("training")))
    for place, group, table in ([(s, group_of(s), by_scene) for s in scenes]
                                + [(g, "pooled", by_group) for g in groups]):
        if any((place, s) in table for s in strategies):
            lines.append([place, group] + [_rate(table[(place, s)]) + f' ({table[(place, s)]["trials"]})'
                                           if (place, s) in table else "–" for s in strategies])
    return ("Goal rate [95% CI] (trials) per scene and strategy", ["scene", "group"] + strategies, lines)


def _most_adopted(usage: list[dict], per_cell: int = 5) -> list[dict]:
    """The first ``per_cell`` entries of each cell (the list is sorted by adoptions within a cell)."""
    counts: dict[tuple, int] = defaultdict(int)
    kept = []
    for u in usage:
        cell = (u["scenario"], u["strategy"], u["vision_noise"], u["casebase_size"])
        counts[cell] += 1
        if counts[cell] <= per_cell:
            kept.append(u)
    return kept


def markdown(summary: dict) -> str:
    md = []
    if "run" in summary:
        plan = summary["run"]["plan"]
        md += [f'Seed {plan["seed"]}, {summary["run"]["layout"]}, '
               f'lockstep; commit {summary["run"]["commit"] or "unknown"}; finished {summary["run"]["finished_utc"]}.', ""]
    for title, head, rows in tables(summary):
        md += [f"### {title}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        md += ["| " + " | ".join(row) + " |" for row in rows]
        md.append("")
    if summary["speed_ratio"]:
        md.append("Retrieval speed ratio, metric median / qcbr median, in the running system:")
        md += [f"- {k}: {v:.1f}×" for k, v in summary["speed_ratio"].items()]
    if summary.get("replays"):
        md += ["", "### Replays", "", "Each recorded trial, and the command that plays it in the browser "
               "(then open http://127.0.0.1:8765, docs/view.md):", ""]
        md += [f'- [{r["file"]}]({r["file"]}): `{r["command"]}`' for r in summary["replays"]]
    return "\n".join(md) + "\n"


def replays(folder: Path) -> list[dict]:
    """Each trial recorded in ``folder/recordings``: its file (relative to the folder) and the
    ``cross view`` command that plays it."""
    return [{"file": f"recordings/{path.name}", "command": f"cross view --replay {path}"}
            for path in sorted((Path(folder) / "recordings").glob("truth-*.jsonl"))]


def write(summary: dict, folder: Path) -> None:
    """``report.md`` and ``report.json`` in the folder, with the replays of its recorded trials."""
    folder = Path(folder)
    summary = {**summary, "replays": replays(folder)}
    (folder / "report.json").write_text(json.dumps(summary, indent=2) + "\n")
    (folder / "report.md").write_text(markdown(summary))


def print_table(summary: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console() if Console().is_terminal else Console(width=200)
    for title, head, rows in tables(summary):
        table = Table(*head, title=title)
        for row in rows:
            table.add_row(*row)
        console.print(table)
    for k, v in summary["speed_ratio"].items():
        console.print(f"retrieval speed ratio metric/qcbr {k}: {v:.1f}x")
