"""The decision role publishes each retrieval on ``decision/retrieval`` on the tick its intent
carries it, and on no other tick, with the trial it was made in: what the experiment's ledger
hears instead of every intent and referee."""

from __future__ import annotations

from cross import keys
from cross.bus import decoder_for
from cross.messages import Retrieved


def test_a_retrieval_is_published_on_exactly_the_ticks_whose_intent_carries_one() -> None:
    from role_chain import play
    from sim_bridge.scenario import load_scenario
    from sim_bridge.trial import Trial

    heard: dict[str, list[Retrieved]] = {"blue/1": [], "blue/2": []}

    def listen(bus) -> None:
        for robot, got in heard.items():
            team, number = robot.split("/")
            bus.subscribe(keys.data_key(team, number, "decision", "retrieval"), Retrieved,
                          lambda key, msg, now, got=got: got.append(msg), decoder_for("test"))

    with Trial(load_scenario("midfield"), seed=1, trial=2) as trial:
        _, stacks = play(trial, {"blue/1": "qcbr", "blue/2": "qcbr", "red/1": "goalie", "red/2": "defender"},
                         max_ticks=400, listen=listen)
    carried = {robot: [(i.tick, i.retrieval) for i in stacks[robot].intents if i.retrieval is not None]
               for robot in heard}
    assert any(carried.values()), "no retrieval was made: nothing to compare"  # positive control
    assert {robot: [(r.tick, r.record) for r in got] for robot, got in heard.items()} == carried
    assert {r.trial for got in heard.values() for r in got} == {2}
