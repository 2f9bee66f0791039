"""What the bench's probe adds to the single-process figures it measures: the bench's trial
(``experiment.bench.play``) with the probe hearing every camera and command, as the bench does for
its camera-to-command latency, and with the clock alone, in turns (docs/performance.md, "The
bench's probe"). A launch sends what another session subscribes to, encoded, even when every role
is in one process; a grid's launches send none of it.

    .venv/bin/python tests/processes/bench_observer.py [--rounds 5]

Prints JSON: each way's real-time factors, CPU-s per simulated second and outcomes, the CPU
ratio of each round (with ÷ without) and its median. Take it with nothing else running.
"""

from __future__ import annotations

import argparse
import json
import statistics

from experiment.bench import play


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=5, help="launches each way, in turns (default 5)")
    args = parser.parse_args()
    if args.rounds < 1:
        parser.error(f"--rounds: {args.rounds} is not above 0")
    runs: dict[str, list[dict]] = {"with_streams": [], "clock_only": []}
    for number in range(args.rounds):
        ways = ["with_streams", "clock_only"] if number % 2 == 0 else ["clock_only", "with_streams"]
        for way in ways:
            runs[way].append(play(1, 0, True, latency=way == "with_streams"))
    ratios = [round(a["cpu_s_per_sim_s"] / b["cpu_s_per_sim_s"], 3) for a, b in zip(*runs.values())]
    print(json.dumps({
        **{way: {"realtime_factor": [r["realtime_factor"] for r in done],
                 "cpu_s_per_sim_s": [r["cpu_s_per_sim_s"] for r in done],
                 "outcome": [r["result"]["outcome"] for r in done]} for way, done in runs.items()},
        "cpu_with_over_without": ratios, "median_ratio": round(statistics.median(ratios), 3),
    }))


if __name__ == "__main__":
    main()
