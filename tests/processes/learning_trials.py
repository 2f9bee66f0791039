"""Learning trials for the tests: real PyBullet trials played by every robot's own roles (the
single-process launch's wiring, :mod:`role_chain`), blue learning, red as goalie and defender."""

from __future__ import annotations

import time

from cross.bus import Bus
from cross.node import NodeLoop
from processes.learning import casebase_path
from qcbr.casebase_io import save_learned
from qcbr.cases import CaseBase
from qcbr.learned import learned
from role_chain import _roles
from sim_bridge.scenario import load_scenario
from sim_bridge.trial import Trial
from sim_bridge.transport import Bridge

OPPONENTS = {"red/1": "goalie", "red/2": "defender"}
MAX_TICKS = 2400


def _answer(loop: NodeLoop, bridge: Bridge, obs, trial: int) -> None:
    bridge.publish(obs, trial)
    for _ in range(1000):
        if not bridge.commands.missing(obs.tick):
            return
        loop.turn(time.monotonic())
    raise RuntimeError(f"tick {obs.tick}: no command from {bridge.commands.missing(obs.tick)}")


def play_trials(scenario: str, seed: int, numbers: range, strategy: str, learning: dict | None,
                listen=lambda bus: None, between=lambda number: None) -> int:
    """Trials ``numbers`` played one after another by the same roles, as a launch plays them: blue
    with ``strategy`` (and ``learning``), red as goalie and defender; the tick that ends a trial
    is published and answered too, as the simulator's trial runner does; ``listen(bus)`` may
    subscribe first, ``between(number)`` is called after each trial. Returns the ticks played."""
    blue = {"blue/1": strategy, "blue/2": strategy}
    extra = {} if learning is None else {"learning": learning}
    loop = NodeLoop(Bus(None), _roles(blue, lambda n, r: r, extra) + _roles(OPPONENTS, lambda n, r: r, {}))
    bridge = Bridge(loop, [*blue, *OPPONENTS], "lockstep")
    listen(loop.bus)
    tick = 0
    for number in numbers:
        with Trial(load_scenario(scenario), seed=seed, trial=number, first_tick=tick) as t:
            obs = t.reset()
            for _ in range(MAX_TICKS):
                _answer(loop, bridge, obs, number)
                if t.outcome is not None:
                    break
                obs = t.step(bridge.commands.take(), bridge.commands.heads)
            tick = obs.tick + 1
        between(number)
    return tick


def empty_bases(folder) -> None:
    for robot in (1, 2):
        save_learned(learned(CaseBase(cases=())), str(casebase_path(str(folder), "blue", robot)))
