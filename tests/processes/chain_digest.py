"""A digest of everything a seeded play puts on the bus, to tell whether a change of the steps'
code changed a single float: plays trials through :mod:`role_chain` (every robot's six roles in
one thread) and hashes, in order, the encoding of every message, each without its wall-clock
fields (:data:`WALL_CLOCK`). What the wall clock times is not played (the heartbeats and the
referee's repeats, :func:`chain_bench._without_wall_clock_traffic`): their number and place
follow the machine's speed.

    .venv/bin/python tests/processes/chain_digest.py [--out FILE]

prints (and writes to ``FILE``) one JSON line per configuration: its name, the messages hashed
and their SHA-256. Two trees whose lines are equal played every configuration alike, message by
message and bit by bit. The configurations cover the default steps (the bench's trial and two
more scenes) and the opt-in paths of localization and perception (KLD-sampling, the robust
options, a kid-size perception profile with its camera latency and unidentified posts), all on
seed 7 (the tuning seed).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import msgspec

sys.path.insert(0, str(Path(__file__).resolve().parent))

from chain_bench import _without_wall_clock_traffic  # noqa: E402
from role_chain import play  # noqa: E402

from cross.messages import Heartbeat, Retrieved  # noqa: E402
from sim_bridge.perception import resolve  # noqa: E402
from sim_bridge.scenario import load_scenario  # noqa: E402
from sim_bridge.trial import Trial  # noqa: E402

STRATEGIES = {"blue/1": "qcbr", "blue/2": "qcbr", "red/1": "goalie", "red/2": "defender"}
MAX_TICKS = 2400
WALL_CLOCK = frozenset({"stamp_ns", "time_us", "cpu_us"})  # a message's stamp, a retrieval's timing
ROBUST = {"robust": True, "camera_latency_ticks": 1}
CONFIGURATIONS = {  # name: (scenario, trial, perception profile or None, params)
    "midfield-0": ("midfield", 0, None, {}),
    "wing-1": ("wing", 1, None, {}),
    "own-half-0": ("own-half", 0, None, {}),
    "midfield-1-adaptive": ("midfield", 1, None, {"adaptive": True}),
    "wing-0-kidsize": ("wing", 0, "kidsize", {}),
    "wing-0-kidsize-robust": ("wing", 0, "kidsize", ROBUST),
    "midfield-2-harsh-robust-adaptive": ("midfield", 2, "harsh", {**ROBUST, "adaptive": True}),
}


def _without_wall_clock(value):
    if isinstance(value, dict):
        return {key: _without_wall_clock(item) for key, item in value.items() if key not in WALL_CLOCK}
    if isinstance(value, list):
        return [_without_wall_clock(item) for item in value]
    return value


def digest(scenario: str, trial: int, perception: str | None, params: dict) -> dict:
    """Play one configuration on seed 7; the count and SHA-256 of the messages it put."""
    sha, count = hashlib.sha256(), [0]

    def tap(key: str, message) -> None:
        # A retrieval repeats its intent's record: left out, so trees from before it was
        # published give the same digests.
        if not isinstance(message, (Heartbeat, Retrieved)):
            sha.update(key.encode())
            sha.update(msgspec.msgpack.encode(_without_wall_clock(msgspec.to_builtins(message))))
            count[0] += 1

    profile = None if perception is None else resolve(perception)
    with Trial(load_scenario(scenario), seed=7, trial=trial, perception=profile) as played:
        play(played, STRATEGIES, MAX_TICKS, params=params, listen=lambda bus: setattr(bus, "tap", tap))
        outcome = played.outcome
    return {"messages": count[0], "sha256": sha.hexdigest(),
            "outcome": None if outcome is None else [outcome.kind, outcome.t_s]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, help="also write the lines here")
    parser.add_argument("--only", action="append", default=[], help="a configuration's name, repeatable")
    args = parser.parse_args()
    unknown = sorted(set(args.only) - set(CONFIGURATIONS))
    if unknown:
        print(f"error: --only {unknown[0]}: unknown (known: {', '.join(CONFIGURATIONS)})", file=sys.stderr)
        return 2
    _without_wall_clock_traffic()
    lines = []
    for name, configuration in CONFIGURATIONS.items():
        if args.only and name not in args.only:
            continue
        lines.append(json.dumps({"name": name, **digest(*configuration)}))
        print(lines[-1], flush=True)
    if args.out:
        args.out.write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
