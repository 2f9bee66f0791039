"""One part of the chain alone, on the inputs it had in the bench's trial, for instruction counts
of that part: localization's or vision's steps of all four robots, or the simulator's ticks.

    .venv/bin/python tests/processes/step_replay.py capture --out FILE
    .venv/bin/python tests/processes/step_replay.py replay FILE --part localization [--repeat N]

``capture`` plays the trial of :mod:`chain_bench` (midfield, seed 1, trial 0, blue qcbr against
the red goalkeeper and defender) and writes every call of every robot's localization and vision
roles (their resets and steps, with their inputs) and every tick's commands and heads, with a
SHA-256 of what each part returned in the play. ``replay`` builds fresh roles (or a fresh trial)
and makes the same calls ``--repeat`` times, then prints a SHA-256 of what they returned and
whether it is the play's (``same_as_captured``: the replay is the part as it ran in the chain),
so a replay also tells whether a change of the part's code changed a float. The count of a part
is that of ``--repeat 2`` less that of ``--repeat 1`` (the same imports and the same first
replay)::

    PYTHONHASHSEED=0 valgrind --tool=callgrind .venv/bin/python tests/processes/step_replay.py \
        replay FILE --part localization --repeat 2
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import importlib
import json
import pickle
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import msgspec  # noqa: E402
from chain_bench import STRATEGIES, _without_wall_clock_traffic  # noqa: E402
from role_chain import play  # noqa: E402

from cross.role import RoleContext  # noqa: E402
from sim_bridge.scenario import load_scenario  # noqa: E402
from sim_bridge.trial import Trial  # noqa: E402

ROLES = ("localization", "vision")
PARTS = (*ROLES, "simulator")
MAX_TICKS = 2000


def _context(key: str) -> RoleContext:
    team, robot = key.split("/")
    teams = [int(k.split("/")[1]) for k in STRATEGIES if k.startswith(team + "/")]
    return RoleContext(team=team, robot=int(robot), params={"strategy": STRATEGIES[key], "team_robots": teams})


def _digest(outputs: list) -> str:
    """The SHA-256 of a part's outputs (messages, or their builtins), in order."""
    return hashlib.sha256(msgspec.msgpack.encode([msgspec.to_builtins(o) for o in outputs])).hexdigest()


def capture() -> dict:
    """The bench trial's calls: ``{"roles": [(key, role, "step"|"reset", argument)], "ticks":
    [(commands, heads)], "sha256": {part: digest of its outputs}}``, in the order they were made."""
    calls: list = []
    ticks: list = []
    # as each output was returned: the shell stamps a message's tick and time afterwards
    outputs: dict[str, list] = {part: [] for part in PARTS}

    def record(ctx: RoleContext, name: str, role):
        key = f"{ctx.team}/{ctx.robot}"

        def step(inputs, step=role.step):
            calls.append((key, name, "step", inputs))
            produced = step(inputs)
            outputs[name].append(msgspec.to_builtins(produced))
            return produced

        def reset(referee, reset=role.reset):
            calls.append((key, name, "reset", referee))
            return reset(referee)

        return dataclasses.replace(role, step=step, reset=None if role.reset is None else reset)

    import role_chain

    built = role_chain._roles

    def roles(strategies, wrap, params):
        return [(ctx, record(ctx, role.name, role) if role.name in ROLES else role)
                for ctx, role in built(strategies, wrap, params)]

    role_chain._roles = roles
    try:
        with Trial(load_scenario("midfield"), seed=1, trial=0) as trial:
            step, reset = trial.step, trial.reset

            def start():
                outputs["simulator"].append(msgspec.to_builtins(observed := reset()))
                return observed

            def tick(commands, heads):
                ticks.append((dict(commands), dict(heads)))
                outputs["simulator"].append(msgspec.to_builtins(observed := step(commands, heads)))
                return observed

            trial.reset, trial.step = start, tick
            play(trial, STRATEGIES, MAX_TICKS)
    finally:
        role_chain._roles = built
    return {"roles": calls, "ticks": ticks, "sha256": {part: _digest(out) for part, out in outputs.items()}}


def replay_roles(calls: list, part: str) -> list:
    roles = {}
    out = []
    for key, name, kind, argument in calls:
        if name != part:
            continue
        if key not in roles:
            roles[key] = importlib.import_module(f"processes.{name}").make_role(_context(key))
        role = roles[key]
        if kind == "reset":
            role.reset(argument)
        else:
            out.append(role.step(argument))
    return out


def replay_simulator(ticks: list) -> list:
    with Trial(load_scenario("midfield"), seed=1, trial=0) as trial:
        out = [trial.reset()]
        out += [trial.step(commands, heads) for commands, heads in ticks]
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    cap = sub.add_parser("capture")
    cap.add_argument("--out", type=Path, required=True)
    rep = sub.add_parser("replay")
    rep.add_argument("file", type=Path)
    rep.add_argument("--part", choices=PARTS, required=True)
    rep.add_argument("--repeat", type=int, default=1)
    args = parser.parse_args()
    if args.command == "capture" and not args.out.parent.is_dir():
        parser.error(f"--out: no folder {str(args.out.parent)!r} to write the capture in")
    if args.command == "replay" and args.repeat < 1:
        parser.error(f"--repeat: expected at least 1, got {args.repeat}")
    if args.command == "replay" and not args.file.is_file():
        parser.error(f"file: no capture at {str(args.file)!r}")
    _without_wall_clock_traffic()
    if args.command == "capture":
        args.out.write_bytes(pickle.dumps(capture()))
        return 0
    captured = pickle.loads(args.file.read_bytes())
    for _ in range(args.repeat):
        if args.part == "simulator":
            out = replay_simulator(captured["ticks"])
        else:
            out = replay_roles(captured["roles"], args.part)
    sha = _digest(out)
    played = captured.get("sha256", {}).get(args.part)  # None: a capture from before it kept one
    print(json.dumps({"part": args.part, "calls": len(out), "sha256": sha,
                      "same_as_captured": None if played is None else sha == played}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
