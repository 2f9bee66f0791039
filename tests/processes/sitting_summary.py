"""The figures of a ``one_sitting.sh`` folder as one JSON object: per tree, the mean and every
round of the grid's trials per hour and CPU-s per simulated second, the bench's real-time
factors and CPU, the chain's milliseconds per tick; and how many of the grid's outcomes differ
from the first tree's first round.

    .venv/bin/python tests/processes/sitting_summary.py OUT
"""

from __future__ import annotations

import json
import re
import statistics
import sys
from pathlib import Path


def _trials(path: Path) -> dict[tuple, tuple]:
    return {(r["scenario"], r["strategy"], r["trial"]): (r["outcome"], r["t_outcome_s"])
            for r in map(json.loads, path.open())}


def _of(values: list[float]) -> dict:
    return {"mean": round(statistics.mean(values), 4), "rounds": values}


def summary(out: Path) -> dict:
    grids: dict[str, list[tuple[int, float, float]]] = {}
    for line in (out / "times.txt").read_text().splitlines():
        name, run, wall, user, system = re.match(r"(\S+) (\d+) grid wall ([\d.]+) user ([\d.]+) sys ([\d.]+)",
                                                 line).groups()
        grids.setdefault(name, []).append((int(run), float(wall), float(user) + float(system)))
    first = next(iter(grids))
    reference = _trials(out / f"{first}-1" / "trials.jsonl")
    trees = {}
    for name, runs in grids.items():
        played = [_trials(out / f"{name}-{run}" / "trials.jsonl") for run, *_ in runs]
        sim_s = [sum(t for _, t in trials.values()) for trials in played]
        benches = [json.loads((out / f"{name}-{run}-bench.json").read_text()) for run, *_ in runs]
        chains = [json.loads((out / f"{name}-{run}-chain.json").read_text()) for run, *_ in runs]
        trees[name] = {
            "grid_trials_per_hour": _of([round(len(t) * 3600 / wall) for t, (_, wall, _) in zip(played, runs)]),
            "grid_cpu_s_per_sim_s": _of([round(cpu / s, 4) for s, (*_, cpu) in zip(sim_s, runs)]),
            "outcomes_differing_from_first": [sum(t.get(k) != v for k, v in reference.items()) for t in played],
            "multi_process_realtime_factor": _of([b["multi_process_realtime_factor"] for b in benches]),
            "single_process_realtime_factor": _of([b["single_process_realtime_factor"] for b in benches]),
            "multi_process_cpu_s_per_sim_s": _of([b["cpu_s_per_sim_s"]["multi_process"] for b in benches]),
            "single_process_cpu_s_per_sim_s": _of([b["cpu_s_per_sim_s"]["single_process"] for b in benches]),
            "multi_process_camera_to_command_p95_ms": _of([b["camera_to_command_ms"]["p95"] for b in benches]),
            "chain_ms_per_tick": _of([c["ms_per_tick"] for c in chains]),
        }
    return trees


if __name__ == "__main__":
    print(json.dumps(summary(Path(sys.argv[1]))))
