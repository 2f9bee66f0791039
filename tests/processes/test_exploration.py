"""Exploration (processes/strategies/exploration.py): seeded variations of the reactive play,
played through each method's own retrieval, and retained when they score."""

from __future__ import annotations

import dataclasses

import pytest

from cross.messages import PassAction, Referee
from processes.learning import Learner, LearningParams, casebase_path
from processes.strategies.exploration import EXPLORE_PREFIX, Explorer, ExploreParams
from processes.strategies.metric import Metric, MetricParams
from processes.strategies.playbook import SITUATIONS
from processes.strategies.qcbr import Qcbr, QcbrParams
from processes.field import HALF_LENGTH_M, HALF_WIDTH_M
from qcbr.casebase_io import load_learned
from qcbr.cases import CaseBase, Kick, Pass, WalkTo
from role_scenes import coordinator_view, view

EMPTY = str(SITUATIONS.parent / "no-situations.toml")
ALWAYS = ExploreParams(rate=1.0)


def test_the_same_trial_draws_the_same_variations_and_another_trial_others():
    s = view("kickoff-pass-right")
    first, again, other = Explorer(ALWAYS, "blue", 1), Explorer(ALWAYS, "blue", 1), Explorer(ALWAYS, "blue", 1)
    first.reset(7, 3), again.reset(7, 3), other.reset(7, 4)
    a = [first.vary(s) for _ in range(5)]
    assert a == [again.vary(s) for _ in range(5)]
    assert [v.teammate_targets for v in a] != [v.teammate_targets for v in (other.vary(s) for _ in range(5))]
    assert [v.id for v in a] == [f"{EXPLORE_PREFIX}{i}" for i in range(1, 6)]


def test_a_variation_passes_to_a_run_ahead_of_the_ball_inside_the_field():
    s = view("kickoff-pass-right")
    explorer = Explorer(ExploreParams(rate=1.0, ahead_m=(0.5, 2.5), across_m=1.5), "blue", 1)
    for trial in range(40):
        explorer.reset(1, trial)
        v = explorer.vary(s)
        (tx, ty), (bx, by) = v.teammate_targets[0], v.ball
        assert 0.5 <= tx - bx <= 2.5 or tx == pytest.approx(HALF_LENGTH_M - 0.3)
        assert abs(ty - by) <= 1.5 + 1e-9 and abs(ty) <= HALF_WIDTH_M - 0.3
        assert v.coordinator_actions == [Pass(to="teammate1")] and v.teammate_actions[0] == [Kick(target="goal")]


def test_a_red_coordinator_explores_towards_its_own_attack():
    """The same robot's draws in a scene and in that scene turned round for a team attacking -x:
    the same variation in the authored frame."""
    one, other = Explorer(ALWAYS, "red", 1), Explorer(ALWAYS, "red", 1)
    one.reset(1, 0), other.reset(1, 0)
    a, b = one.vary(view("kickoff-pass-right")), other.vary(view("kickoff-pass-right", team="red"))
    flat = lambda v: [*v.ball, *v.coordinator, *(x for p in v.teammates + v.teammate_targets for x in p)]  # noqa: E731
    assert flat(a) == pytest.approx(flat(b), abs=1e-9)


def test_rate_zero_and_no_teammate_explore_nothing():
    s = view("kickoff-pass-right")
    assert Explorer(ExploreParams(rate=0.0), "blue", 1).vary(s) is None
    assert Explorer(ALWAYS, "blue", 1).vary(dataclasses.replace(s, teammates=[])) is None
    assert Explorer(ALWAYS, "blue", 1).vary(dataclasses.replace(s, pose=None)) is None


@pytest.mark.parametrize("make", [lambda: Qcbr(QcbrParams(situations=EMPTY)), lambda: Metric(MetricParams(situations=EMPTY))])
def test_both_methods_play_a_variation_where_no_case_applies(make):
    scene, _ = coordinator_view("kickoff-pass-right")
    plain = make()
    assert plain.decide(scene).retrieval.fallback  # the positive control: no case, the reactive play
    player = make()
    player.explorer = Explorer(ALWAYS, "blue", 1)
    chosen = player.decide(scene)
    assert not chosen.retrieval.fallback and chosen.retrieval.reason.startswith("exploring")
    assert chosen.case == f"{EXPLORE_PREFIX}1" and chosen.case in player.explorer.cases
    (mate,) = chosen.assignments
    assert mate.robot == 2 and [a.kind for a in mate.actions] == ["walk_to", "kick"]
    assert isinstance(chosen.action, (PassAction,)) or chosen.action.kind == "walk_to"
    assert player.retriever.casebase.cases == ()  # its own case base is back


def test_a_variation_that_scores_is_retained_with_its_pass(tmp_path):
    player = Qcbr(QcbrParams(situations=EMPTY))
    learner = Learner(player, "blue", 1, LearningParams(folder=str(tmp_path), explore={"rate": 1.0}), [1, 2])
    learner.reset(Referee(state="initial", seed=7, trial=0))
    scene, _ = coordinator_view("kickoff-pass-right")
    for tick in range(scene.tick, scene.tick + 3):
        s = dataclasses.replace(scene, tick=tick)
        learner.observe(s, player.decide(s), None)
    s = dataclasses.replace(scene, tick=scene.tick + 3)
    (verdict,) = learner.observe(s, player.decide(s), Referee(state="finished", outcome="goal"))
    assert verdict.case.startswith(EXPLORE_PREFIX) and not verdict.fallback
    base = load_learned(str(casebase_path(str(tmp_path), "blue", 1)))
    kept, mirror = base.cases.cases
    assert (kept.id, mirror.id) == ("retained-blue-1-0", "retained-blue-1-0~mirror")
    assert kept.solution.coordinator == (Pass(to="teammate1"),)
    assert isinstance(kept.solution.teammates[0][0], WalkTo) and kept.solution.teammates[0][1] == Kick(target="goal")
    assert base.records[kept.id].credit.goal == 1
    player.reset()
    again = player.decide(dataclasses.replace(scene, tick=scene.tick + 10))
    assert again.retrieval.case == kept.id and not again.retrieval.reason.startswith("exploring")


@pytest.mark.parametrize("explore, field", [({"rate": 1.5}, "explore.rate"), ({"ahead_m": [2.0, 1.0]}, "explore"),
                                            ({"often": 1}, "explore")])
def test_bad_exploration_parameters_are_refused_naming_them(tmp_path, explore, field):
    with pytest.raises(ValueError, match=field):
        LearningParams(folder=str(tmp_path), explore=explore)


def test_a_frozen_learner_does_not_explore(tmp_path):
    player = Qcbr(QcbrParams(situations=EMPTY))
    Learner(player, "blue", 1, LearningParams(folder=str(tmp_path), explore={"rate": 1.0}, frozen=True), [1, 2])
    assert player.explorer is None


@pytest.mark.slow
def test_exploring_trials_replay_exactly_from_an_empty_base(tmp_path):
    """Two plays of the same seeded trials with exploration on, from empty case bases: the same
    intents tick for tick and the same case-base files; the positive control is that variations
    were played at all."""
    import msgspec
    from cross.bus import decoder_for
    from cross.messages import Intent
    from learning_trials import empty_bases, play_trials

    def decided(i: Intent) -> tuple:
        """What an intent decides, without its wall-clock stamp and timings."""
        r = i.retrieval
        return (i.tick, msgspec.msgpack.encode(i.action), i.case, msgspec.msgpack.encode(i.assignments),
                None if r is None else r.case, "" if r is None else r.reason)

    runs = []
    for name in ("first", "again"):
        folder = tmp_path / name
        folder.mkdir()
        empty_bases(folder)
        intents: list[tuple] = []

        def listen(bus, intents=intents):
            for robot in (1, 2):
                bus.subscribe(f"cross/blue/{robot}/decision/intent", Intent,
                              lambda k, i, now: intents.append(decided(i)), decoder_for("test"))

        play_trials("midfield", 7, range(2), "qcbr", {"folder": str(folder), "explore": {"rate": 0.5}}, listen)
        files = [casebase_path(str(folder), "blue", r).read_bytes() for r in (1, 2)]
        runs.append((intents, files))
    assert any(reason.startswith("exploring") for *_, reason in runs[0][0]), "no variation was played"
    assert runs[0] == runs[1]


def test_a_case_that_passes_to_no_one_is_varied_and_a_pass_is_not(tmp_path):
    from processes.strategies.playbook import casebase

    scene, _ = coordinator_view("kickoff-pass-right")
    shots = CaseBase(cases=tuple(c for c in casebase(SITUATIONS, "attack", "ball").cases if c.id.startswith("open-shot")))
    passes = CaseBase(cases=tuple(c for c in casebase(SITUATIONS, "attack", "ball").cases if c.id.startswith("kickoff-pass-right")))
    for base, varied in ((shots, True), (passes, False)):
        player = Qcbr(QcbrParams(threshold=0.0))
        player.use_casebase(base)
        player.explorer = Explorer(ALWAYS, "blue", 1)
        chosen = player.decide(scene)
        assert not chosen.retrieval.fallback
        assert chosen.retrieval.reason.startswith("exploring") == varied
