"""The decision role learning in play: real PyBullet trials played by every robot's own roles (the
single-process launch's wiring, :mod:`role_chain`), each robot's case base on disk."""

from __future__ import annotations

import dataclasses

import msgspec
import pytest

from cross.bus import Bus, decoder_for
from cross.config import ConfigError
from cross.messages import Referee
from cross.preflight import ParamsError
from processes.case_sharing import CaseShare, CreditNote
from processes.decision import Decision, DecisionParams, DecisionRoleParams
from processes.learning import Learner, LearningParams, casebase_path
from processes.params_check import check_robots_params
from processes.strategies.playbook import SITUATIONS
from processes.strategies.qcbr import Qcbr
from qcbr.casebase_io import load_learned, save_learned
from qcbr.cases import CaseBase
from qcbr.learned import credit, learned, retain
from qcbr.mirror import mirror_case
from learning_trials import empty_bases, play_trials
from role_scenes import coordinator_view

SHIPPED_DATA = SITUATIONS.parent


@pytest.mark.slow
@pytest.mark.parametrize("strategy", ["qcbr", "metric"])
def test_a_reactive_goal_is_retained_and_played_again_after_a_restart(tmp_path, strategy) -> None:
    """From empty case bases every play is reactive; a goal leaves a retained case in the scorer's
    file, credited with it, and roles started afresh on those files retrieve that case."""
    empty_bases(tmp_path)
    play_trials("midfield", 7, range(1), strategy, {"folder": str(tmp_path)})
    bases = [load_learned(str(casebase_path(str(tmp_path), "blue", r))) for r in (1, 2)]
    retained = {cid: rec for b in bases for cid, rec in b.records.items() if rec.origin == "retained"}
    played = {cid: rec for cid, rec in retained.items() if not cid.endswith("~mirror")}
    assert played and all(rec.credit.goal >= 1 for rec in played.values())
    policy = LearningParams(folder=str(tmp_path)).learning_policy()
    for b in bases:
        for case in (c for c in b.cases.cases if c.id in played):
            # its mirror is in: kept as ~mirror, or merged into a case (a symmetric play, into itself)
            assert len(retain(b, mirror_case(case), policy)[0].cases) == len(b.cases)
    assert any(cid + "~mirror" in retained for cid in played)
    for b in bases:
        assert len(b.cases) == sum(rec.origin == "retained" for rec in b.records.values())
        case = next(iter(b.cases.cases), None)
        if case is not None:
            assert case.metric is not None and case.problem.shape[0] == len(case.metric.teammates)

    restarted = [Decision("blue", r, strategy, learning=LearningParams(folder=str(tmp_path))) for r in (1, 2)]
    assert [len(d.strategy.retriever.casebase) for d in restarted] == [len(b.cases) for b in bases]


@pytest.mark.slow
def test_teammates_share_what_they_learn_within_their_budget(tmp_path) -> None:
    """With sharing on, the case one robot retains reaches its teammate's file too; each robot's
    share messages stay within ``bytes_per_s`` over the trials (measured on the bus)."""
    empty_bases(tmp_path)
    sent: dict[int, int] = {1: 0, 2: 0}

    def listen(bus: Bus) -> None:
        for robot in (1, 2):
            bus.subscribe(f"cross/blue/{robot}/decision/learned", CaseShare,
                          lambda k, share, now: sent.__setitem__(share.robot, sent[share.robot] +
                                                                 len(msgspec.msgpack.encode(share))),
                          decoder_for("test"))

    def bases():
        return [load_learned(str(casebase_path(str(tmp_path), "blue", r))) for r in (1, 2)]

    def own(b, robot: int) -> set[str]:
        return {cid for cid in b.records if cid.startswith(f"retained-blue-{robot}-")}

    before_last = []
    ticks = play_trials("midfield", 7, range(3), "qcbr", {"folder": str(tmp_path), "share": {"bytes_per_s": 300.0}},
                        listen, lambda number: before_last.append([own(b, r) for r, b in zip((1, 2), bases())]))
    first_two = before_last[1]
    assert first_two[0] | first_two[1]
    final = bases()
    assert first_two[0] <= set(final[1].records) and first_two[1] <= set(final[0].records)  # each holds the other's
    seconds = ticks * 0.05
    rates = {robot: sent[robot] / seconds for robot in sent}
    print(f"share bytes per second over {seconds:.1f} s of play: {rates}")
    assert all(0 < sent[r] <= 4096 + 300.0 * seconds for r in (1, 2) if first_two[r - 1])


def test_learning_off_leaves_no_file_and_no_learner(tmp_path) -> None:
    decision = Decision("blue", 1, "qcbr")
    assert decision.learner is None
    learning = Decision("blue", 1, "qcbr", learning=LearningParams(folder=str(tmp_path / "cb")))
    assert learning.learner is not None and not list((tmp_path / "cb").iterdir())  # nothing learned yet
    # a missing file: the shipped base, every case authored, retrieved from as the strategy does
    assert learning.strategy.retriever.casebase == decision.strategy.retriever.casebase
    assert learning.learner.base.records == {} and learning.learner.base.step == 0
    player = Qcbr()
    retriever = player.retriever
    Learner(player, "blue", 2, LearningParams(folder=str(tmp_path / "cb")))
    assert player.retriever is retriever  # nothing learned yet: the very retriever it had


def test_a_robots_file_that_is_not_a_case_base_is_refused_naming_it(tmp_path) -> None:
    casebase_path(str(tmp_path), "blue", 1).write_text('{"format": "qcbr-casebase/2", "cases": 3}')
    with pytest.raises(ConfigError, match=r"learning: .*blue-1.json"):
        Decision("blue", 1, "qcbr", learning=LearningParams(folder=str(tmp_path)))


@pytest.mark.parametrize("learning,field,message", [
    ({"folder": "x", "policy": {"max_cases": 0}}, "params.learning", r"policy.max_cases 0: Expected `int` >= 1"),
    ({"folder": "x", "judge": {"after_shot_s": -1.0}}, "params.learning", r"after_shot_s -1.0"),
    ({"folder": "x", "policy": {"forget_blow": 0.1}}, "params.learning", r"unknown field `forget_blow`"),
    ({"folder": "/etc/passwd/x"}, "params.learning", r"not a folder this process can write in"),
    ({"folder": ""}, "params.learning", r"length >= 1"),
    ({"folder": "x", "policy": {"reactive_competes": True}}, "params.learning",
     r"policy: learning policy reactive_competes needs rank_by_worth"),
])
def test_bad_learning_parameters_are_refused_before_start(learning, field, message) -> None:
    with pytest.raises(ParamsError, match=message) as refused:
        check_robots_params(["decision"], {}, {"strategy": "qcbr", "learning": learning}, {})
    assert refused.value.field == field


def test_learning_with_a_strategy_without_cases_is_refused() -> None:
    with pytest.raises(ParamsError, match="strategy 'reactive' has no case base to learn in"):
        check_robots_params(["decision"], {}, {"strategy": "reactive", "learning": {"folder": "x"}}, {})
    with pytest.raises(ConfigError, match="has no case base"):
        Decision("red", 1, "goalie", learning=LearningParams(folder="x"))
    assert msgspec.convert({"strategy": "metric", "learning": {"folder": "x"}}, DecisionRoleParams).learning


def test_learning_with_the_goal_object_is_refused_and_without_it_accepted(tmp_path) -> None:
    goal = DecisionParams(strategy_params={"goal": True})
    with pytest.raises(ConfigError, match="goal = true cannot retain cases yet"):
        Decision("blue", 1, "qcbr", goal, learning=LearningParams(folder=str(tmp_path)))
    assert Decision("blue", 1, "qcbr", learning=LearningParams(folder=str(tmp_path))).learner is not None
    with pytest.raises(ParamsError, match="goal = true cannot retain cases yet"):  # and before start
        check_robots_params(["decision"], {}, {"strategy": "qcbr", "strategy_params": {"goal": True},
                                               "learning": {"folder": str(tmp_path)}}, {})
    check_robots_params(["decision"], {}, {"strategy": "qcbr", "learning": {"folder": str(tmp_path)}}, {})


def test_a_reactive_goal_is_saved_with_its_mirror_and_retrieved_at_once(tmp_path) -> None:
    save_learned(learned(CaseBase(cases=())), str(casebase_path(str(tmp_path), "blue", 1)))
    player = Qcbr()
    learner = Learner(player, "blue", 1, LearningParams(folder=str(tmp_path)), [1, 2])
    scene, _ = coordinator_view("kickoff-pass-right")
    for tick in range(scene.tick, scene.tick + 3):
        s = dataclasses.replace(scene, tick=tick)
        assert learner.observe(s, player.decide(s), None) == []
    s = dataclasses.replace(scene, tick=scene.tick + 3)
    (verdict,) = learner.observe(s, player.decide(s), Referee(state="finished", outcome="goal"))
    assert verdict.fallback
    base = load_learned(str(casebase_path(str(tmp_path), "blue", 1)))
    assert [c.id for c in base.cases.cases] == ["retained-blue-1-0", "retained-blue-1-0~mirror"]
    assert base.records["retained-blue-1-0"].credit.goal == 1 and base.records["retained-blue-1-0~mirror"].credit.uses == 0
    player.reset()
    again = player.decide(dataclasses.replace(scene, tick=scene.tick + 10))
    assert again.retrieval.case == "retained-blue-1-0" and not again.retrieval.fallback
    assert again.action.kind == "kick" and all(a.actions[0].kind == "wait" for a in again.assignments)


@pytest.mark.parametrize("outcome", ["blocked", "goal"])
def test_a_competing_reactive_play_is_credited_to_its_own_record(tmp_path, outcome) -> None:
    """With ``reactive_competes`` the reactive play's every outcome is counted in the base's record
    of it (a goal is also retained, as without); the strategy then weighs that worth."""
    save_learned(learned(CaseBase(cases=())), str(casebase_path(str(tmp_path), "blue", 1)))
    player = Qcbr()
    policy = {"rank_by_worth": True, "reactive_competes": True}
    learner = Learner(player, "blue", 1, LearningParams(folder=str(tmp_path), policy=policy, share={}), [1, 2])
    scene, _ = coordinator_view("kickoff-pass-right")
    for tick in range(scene.tick, scene.tick + 3):
        s = dataclasses.replace(scene, tick=tick)
        learner.observe(s, player.decide(s), None)
    s = dataclasses.replace(scene, tick=scene.tick + 3)
    (verdict,) = learner.observe(s, player.decide(s), Referee(state="finished", outcome=outcome))
    assert verdict.fallback
    base = load_learned(str(casebase_path(str(tmp_path), "blue", 1)))
    assert getattr(base.reactive.credit, outcome) == 1 and base.reactive.credit.uses == 1
    assert len(base.cases) == (2 if outcome == "goal" else 0)  # a goal retained with its mirror
    assert player.retriever.prefer.reactive == pytest.approx(((outcome == "goal") + 0.5) / 3)
    assert [n.case for n, _ in learner.outbox.credits][0] == "reactive"  # told to teammates
    learner.receive([CaseShare(team="blue", robot=2, credits=[CreditNote("reactive", "lost")])])
    assert load_learned(str(casebase_path(str(tmp_path), "blue", 1))).reactive.credit.uses == 2


@pytest.mark.slow
def test_a_frozen_learner_plays_from_its_file_and_changes_nothing(tmp_path) -> None:
    """``frozen``, as a snapshot is evaluated: the same trial that teaches an unfrozen robot a case
    (the positive control) leaves a frozen robot's file byte for byte as it was."""
    taught, frozen = tmp_path / "taught", tmp_path / "frozen"
    for folder in (taught, frozen):
        folder.mkdir()
        empty_bases(folder)
    before = {r: casebase_path(str(frozen), "blue", r).read_bytes() for r in (1, 2)}
    play_trials("midfield", 7, range(1), "qcbr", {"folder": str(taught)})
    assert any(len(load_learned(str(casebase_path(str(taught), "blue", r))).cases) for r in (1, 2))
    play_trials("midfield", 7, range(1), "qcbr", {"folder": str(frozen), "frozen": True})
    assert {r: casebase_path(str(frozen), "blue", r).read_bytes() for r in (1, 2)} == before


def test_rank_by_worth_reaches_the_strategy_and_is_off_by_default(tmp_path) -> None:
    player = Qcbr()
    path = casebase_path(str(tmp_path), "blue", 1)
    first = player.retriever.casebase.cases[0].id
    save_learned(credit(learned(player.retriever.casebase), first, "goal"), str(path))
    Learner(player, "blue", 1, LearningParams(folder=str(tmp_path), policy={"rank_by_worth": True}), [1, 2])
    assert player.retriever.prefer.worth == {first: pytest.approx(1.5 / 3)}
    plain = Qcbr()
    Learner(plain, "blue", 1, LearningParams(folder=str(tmp_path)), [1, 2])
    assert plain.retriever.prefer is None


def test_the_shipped_empty_playbook_starts_both_methods_with_no_case(tmp_path) -> None:
    from processes.strategies.metric import Metric, MetricParams
    from processes.strategies.qcbr import QcbrParams
    empty = str(SHIPPED_DATA / "no-situations.toml")
    scene, _ = coordinator_view("kickoff-pass-right")
    for player in (Qcbr(QcbrParams(situations=empty)), Metric(MetricParams(situations=empty))):
        assert player.retriever.casebase.cases == ()
        assert player.decide(scene).retrieval.fallback
        Learner(player, "blue", 1, LearningParams(folder=str(tmp_path / player.name)), [1, 2])
        assert player.retriever.casebase.cases == ()
