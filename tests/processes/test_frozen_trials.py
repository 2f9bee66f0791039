"""Seeded trials replay as frozen: trial 0 of every strategy on every packaged scene, played by
the roles' own declarations on the in-process bus (:mod:`role_chain`, the single-process
launch's wiring without zenoh), ends as it did when the file was written (commit ca04711, the
last before the role contract and the local bus): same outcome, same time, same retrieved cases.
They are played with the filter's fixed particle count (``adaptive = false``), the default when
they were frozen: the oracle that the speed work's exact changes changed nothing. The adaptive
count of today's default plays otherwise; ``tests/e2e/test_frozen_launch_trials.py`` freezes it.

A change that alters play on purpose (a strategy, a step's cost) regenerates the file, and says
so in its commit: ``cross experiment --trials 1 --single-process`` writes the same fields.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

FROZEN = [json.loads(line) for line in (Path(__file__).parent / "data" / "frozen_trials.jsonl").open()]
OPPONENTS = {"red/1": "goalie", "red/2": "defender"}
AS_FROZEN = {"adaptive": False}  # the localization they were frozen with
MAX_TICKS = 2400  # past every scene's time limit


def _play(scenario: str, strategy: str, seed: int, trial: int) -> tuple[str, float, list[str]]:
    from role_chain import play
    from sim_bridge.scenario import load_scenario
    from sim_bridge.trial import Trial

    with Trial(load_scenario(scenario), seed=seed, trial=trial) as t:
        _, stacks = play(t, {"blue/1": strategy, "blue/2": strategy, **OPPONENTS}, MAX_TICKS, params=AS_FROZEN)
        outcome = t.outcome
    made = {(key, i.tick): i.retrieval.case for key, stack in stacks.items() for i in stack.intents
            if i.retrieval is not None}  # a retrieval is one per robot and tick, as the ledger counts them
    return outcome.kind, round(outcome.t_s, 6), sorted(made.values())


@pytest.mark.slow
@pytest.mark.parametrize("frozen", FROZEN, ids=lambda r: f"{r['scenario']}-{r['strategy']}")
def test_a_seeded_trial_replays_as_frozen(frozen) -> None:
    got = _play(frozen["scenario"], frozen["strategy"], frozen["seed"], frozen["trial"])
    assert got == (frozen["outcome"], frozen["t_outcome_s"], frozen["cases"])
