"""The ceiling on a whole match's speed: the bench trial of ``python -m experiment bench`` (midfield,
seed 1, trial 0, blue qcbr against the red goalkeeper and defender) played with every robot's six
roles in one thread (:mod:`role_chain`: the node shell and its lockstep wiring on a bus without
a session: no zenoh, no process), timing each role's steps and the simulator's tick.

    .venv/bin/python tests/processes/chain_bench.py [--repeat N] [--param KEY=VALUE ...]

prints one JSON line: milliseconds per 50 ms tick in all (``ms_per_tick``) and per part
(``parts_ms_per_tick``: the six roles over the four robots, and ``simulator``: physics, sensors and
referee), and ``realtime_factor`` (50 ms over ``ms_per_tick``): no launch of these roles, in any
layout, can go faster on this machine. The best of ``--repeat`` plays (default 3) is reported, with
every play's total beside it, because the machine is shared. ``--param`` gives every robot's
roles a parameter (a TOML value), as a compose file's ``[params]`` would, e.g.
``--param adaptive=false`` for localization with a fixed particle count.

``--polls`` also counts the shell's looks at a node (``_Node.poll``) and the steps they take, per
tick (``polls_per_tick``, ``steps_per_tick``); the counting costs time, so take the timings
without it.

``--steady`` leaves out the heartbeats, whose number follows the wall clock (one per role every
0.25 s), so that what the play executes depends on its inputs alone: the instruction count of
``PYTHONHASHSEED=0 valgrind --tool=callgrind .venv/bin/python tests/processes/chain_bench.py
--repeat 1 --steady`` compares two trees however loaded the machine is.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import json
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from role_chain import play  # noqa: E402

from cross.compose import toml_value  # noqa: E402
from experiment.bench import machine  # noqa: E402
from sim_bridge.constants import CONTROL_DT_S  # noqa: E402
from sim_bridge.scenario import load_scenario  # noqa: E402
from sim_bridge.trial import Trial  # noqa: E402

STRATEGIES = {"blue/1": "qcbr", "blue/2": "qcbr", "red/1": "goalie", "red/2": "defender"}
MAX_TICKS = 2000


def _timed(totals: collections.Counter, part: str, step, started: list[float]):
    def run(*args, **kwargs):
        start = time.perf_counter()
        if not started:  # the play's clock starts at its first step
            started.append(start)
        out = step(*args, **kwargs)
        totals[part] += time.perf_counter() - start
        return out

    return run


def play_once(params: dict, limbs: bool = False) -> tuple[int, float, dict[str, float], str]:
    """One play: (ticks, wall seconds from the first step, seconds per part, outcome)."""
    totals: collections.Counter = collections.Counter()
    started: list[float] = []

    def instrument(name: str, role):
        return dataclasses.replace(role, step=_timed(totals, name, role.step, started))

    with Trial(load_scenario("midfield"), seed=1, trial=0, limbs=limbs) as trial:
        trial.step = _timed(totals, "simulator", trial.step, started)
        observations, _ = play(trial, STRATEGIES, MAX_TICKS, wrap=instrument, params=params)
        wall = time.perf_counter() - started[0]
        return len(observations) - 1, wall, dict(totals), trial.outcome.kind if trial.outcome else "none"


def _without_wall_clock_traffic() -> None:
    """What the wall clock times, not played: the shell's and the simulator's heartbeats once at
    the start, then never, and the referee never repeated for want of one in half a second of wall
    time (for a role that joins late; in lockstep a repeat says nothing new). Their number and
    place follow the machine's speed, and a play without them is the same on every run."""
    import cross.node
    import sim_bridge.transport

    cross.node.NodeLoop.__init__.__defaults__ = (math.inf,)
    sim_bridge.transport.HEARTBEAT_PERIOD_S = math.inf
    sim_bridge.transport.REFEREE_AGAIN_S = math.inf


def _counting_polls() -> collections.Counter:
    """Counts every poll of a node and every step it takes, from now on."""
    import cross.node

    counts: collections.Counter = collections.Counter()
    for name in ("poll", "_step"):
        def counted(self, *args, _name=name, _original=getattr(cross.node._Node, name)):
            counts[_name] += 1
            return _original(self, *args)

        setattr(cross.node._Node, name, counted)
    return counts


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3, help="plays; the fastest is reported (default 3)")
    parser.add_argument("--param", action="append", default=[], help="KEY=VALUE for every role, repeatable")
    parser.add_argument("--steady", action="store_true", help="no heartbeats or referee repeats (for instruction counts)")
    parser.add_argument("--polls", action="store_true", help="count the shell's polls and steps per tick")
    parser.add_argument("--limbs", action="store_true", help="the humanoids with their visual limbs (sim.limbs)")
    args = parser.parse_args()
    if args.steady:
        _without_wall_clock_traffic()
    counts = _counting_polls() if args.polls else None
    params = {key: toml_value(value) for key, _, value in (item.partition("=") for item in args.param)}
    if args.repeat < 1:
        print("error: --repeat: expected at least 1", file=sys.stderr)
        return 2
    plays = [play_once(params, args.limbs) for _ in range(args.repeat)]
    ticks, wall, parts, outcome = min(plays, key=lambda play: play[1] / play[0])
    ms_per_tick = 1000 * wall / ticks
    polls = {} if counts is None else {
        "polls_per_tick": round(counts["poll"] / sum(t for t, _, _, _ in plays), 2),
        "steps_per_tick": round(counts["_step"] / sum(t for t, _, _, _ in plays), 2),
    }
    print(json.dumps({
        **polls, "ticks": ticks, "outcome": outcome, "ms_per_tick": round(ms_per_tick, 3),
        "realtime_factor": round(1000 * CONTROL_DT_S / ms_per_tick, 2),
        "parts_ms_per_tick": {part: round(1000 * s / ticks, 3) for part, s in sorted(parts.items(), key=lambda kv: -kv[1])},
        "plays_ms_per_tick": [round(1000 * w / t, 3) for t, w, _, _ in plays],
        **machine(), "params": params,
    }))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
