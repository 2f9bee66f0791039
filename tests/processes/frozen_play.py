"""The trials frozen at the baseline (``data/frozen_trials.jsonl``: trial 0 of every strategy on
every packaged scene, commit ca04711) and how they are played: by the roles' own declarations on
the in-process bus (:mod:`role_chain`), with the localization and the humanoids' limbs they were
frozen with.
``test_frozen_trials.py`` checks them; ``limbs_probe.py`` plays them without the limbs."""

from __future__ import annotations

import json
from pathlib import Path

FROZEN = [json.loads(line) for line in (Path(__file__).parent / "data" / "frozen_trials.jsonl").open()]
OPPONENTS = {"red/1": "goalie", "red/2": "defender"}
AS_FROZEN = {"adaptive": False}  # the fixed particle count, the default when they were frozen
MAX_TICKS = 2400  # past every scene's time limit


def play_frozen(frozen: dict, params: dict | None = None, limbs: bool = True) -> tuple[str, float, list[str]]:
    """The outcome, its time and the retrieved cases of the frozen trial ``frozen`` played now,
    every robot's roles given ``params`` too, the humanoids with their visual ``limbs`` (as frozen)
    or not."""
    from role_chain import play
    from sim_bridge.scenario import load_scenario
    from sim_bridge.trial import Trial

    strategy = frozen["strategy"]
    with Trial(load_scenario(frozen["scenario"]), seed=frozen["seed"], trial=frozen["trial"], limbs=limbs) as t:
        _, stacks = play(t, {"blue/1": strategy, "blue/2": strategy, **OPPONENTS}, MAX_TICKS, params={**AS_FROZEN, **(params or {})})
        outcome = t.outcome
    made = {(key, i.tick): i.retrieval.case for key, stack in stacks.items() for i in stack.intents
            if i.retrieval is not None}  # a retrieval is one per robot and tick, as the ledger counts them
    return outcome.kind, round(outcome.t_s, 6), sorted(made.values())
