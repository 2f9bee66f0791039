"""What a trial's start costs on a new physics client against one kept across a launch's trials
(``sim_bridge.trial_runner``: one client a launch, emptied by ``resetSimulation``), in CPU time
of this process (docs/performance.md, "One physics client a launch").

    .venv/bin/python tests/processes/world_build_probe.py [--rounds 40] [--scenario midfield]

Each round builds trial ``round`` of the scene both ways, in turns (which goes first alternates),
and times ``Trial.reset`` (the world, the robots, the ball) and, on the new client, the connect
and disconnect around it. Prints medians as JSON, and their ratio. Take it with nothing else
running.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

from sim_bridge.scenario import ScenarioError, load_scenario
from sim_bridge.trial import Trial
from sim_bridge.world import connect


def _cpu_ms(action) -> float:
    start = time.process_time()
    action()
    return (time.process_time() - start) * 1e3


def _on_a_new_client(scenario, number: int) -> float:
    def start() -> None:
        physics = connect()
        try:
            with Trial(scenario, 1, number, physics=physics) as trial:
                trial.reset()
        finally:
            physics.disconnect()

    return _cpu_ms(start)


def _on_a_kept_client(scenario, number: int, physics) -> float:
    def start() -> None:
        with Trial(scenario, 1, number, physics=physics) as trial:
            trial.reset()

    return _cpu_ms(start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=40, help="trials built each way (default 40)")
    parser.add_argument("--scenario", default="midfield", help="packaged scene or TOML file (default midfield)")
    args = parser.parse_args()
    if args.rounds < 1:
        parser.error(f"--rounds: {args.rounds} is not above 0")
    try:
        scenario = load_scenario(args.scenario)
    except ScenarioError as exc:
        parser.error(f"--scenario: {exc}")
    new, kept = [], []
    physics = connect()
    try:
        _on_a_kept_client(scenario, 0, physics)  # the kept client's first world, as a launch's first trial
        for number in range(args.rounds):
            if number % 2:
                new.append(_on_a_new_client(scenario, number))
                kept.append(_on_a_kept_client(scenario, number, physics))
            else:
                kept.append(_on_a_kept_client(scenario, number, physics))
                new.append(_on_a_new_client(scenario, number))
    finally:
        physics.disconnect()
    new_ms, kept_ms = statistics.median(new), statistics.median(kept)
    print(json.dumps({"rounds": args.rounds, "scenario": scenario.name,
                      "new_client_cpu_ms": round(new_ms, 2), "kept_client_cpu_ms": round(kept_ms, 2),
                      "saved_cpu_ms_per_trial": round(new_ms - kept_ms, 2),
                      "new_over_kept": round(new_ms / kept_ms, 2)}))


if __name__ == "__main__":
    main()
