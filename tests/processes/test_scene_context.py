"""The scene context of credit in context (processes/strategies/scene_context.py), and a learner
crediting its plays in it: the same scene gives the same context whichever way the coordinator
faces and whichever team it plays for; scenes elsewhere on the field give another."""

from __future__ import annotations

import dataclasses

import msgspec
import pytest

from cross.messages import Referee
from processes.case_sharing import CaseShare, CreditNote
from processes.learning import Learner, LearningParams, casebase_path
from processes.strategies.qcbr import Qcbr
from processes.strategies.scene_context import scene_context
from qcbr.casebase_io import load_learned
from qcbr.credit import InContext
from role_scenes import coordinator_view, view


def test_the_same_scene_has_one_context_whatever_the_heading_and_the_team():
    mid = scene_context(view("kickoff-pass-right"))
    assert mid.startswith("ball ") and " goal " in mid and " mates " in mid
    assert scene_context(view("kickoff-pass-right", heading_rad=1.0)) == mid
    assert scene_context(view("kickoff-pass-right", team="red")) == mid


def test_scenes_elsewhere_on_the_field_have_other_contexts():
    contexts = {scene_context(view(case)) for case in ("kickoff-pass-right", "wing-cutback", "open-shot")}
    assert len(contexts) == 3


def test_no_pose_or_no_ball_is_no_context():
    s = view("kickoff-pass-right")
    assert scene_context(dataclasses.replace(s, pose=None)) is None
    no_ball = dataclasses.replace(s, percepts=msgspec.structs.replace(s.percepts, ball=None))
    assert scene_context(no_ball) is None


def _adopt_and_end(learner: Learner, player: Qcbr, scene, outcome: str):
    for tick in range(scene.tick, scene.tick + 3):
        s = dataclasses.replace(scene, tick=tick)
        learner.observe(s, player.decide(s), None)
    s = dataclasses.replace(scene, tick=scene.tick + 3)
    return learner.observe(s, player.decide(s), Referee(state="finished", outcome=outcome))


@pytest.mark.parametrize("context", ["scene", "none"])
def test_a_learner_credits_a_play_in_its_scene_context_only_when_asked(tmp_path, context) -> None:
    player = Qcbr()
    policy = {"rank_by_worth": True, "context": context}
    learner = Learner(player, "blue", 1, LearningParams(folder=str(tmp_path), policy=policy), [1, 2])
    scene, _ = coordinator_view("kickoff-pass-right")
    (verdict,) = _adopt_and_end(learner, player, scene, "goal")
    assert not verdict.fallback  # the positive control: a case was adopted and credited
    record = load_learned(str(casebase_path(str(tmp_path), "blue", 1))).records[verdict.case]
    assert record.credit.goal == 1
    want = (InContext(scene_context(scene), record.credit),) if context == "scene" else ()
    assert record.contexts == want
    if context == "scene":
        assert player.retriever.prefer.in_context == {scene_context(scene): {verdict.case: pytest.approx(1.0 / 3 + 2 * (1.5 / 3) / 3)}}
        assert player.context(scene) == scene_context(scene)
    else:
        assert player.context(scene) is None


def test_a_shared_credit_in_context_is_counted_in_its_context(tmp_path) -> None:
    player = Qcbr()
    case = player.retriever.casebase.cases[0].id
    policy = {"rank_by_worth": True, "context": "scene"}
    learner = Learner(player, "blue", 1, LearningParams(folder=str(tmp_path), policy=policy, share={}), [1, 2])
    learner.receive([CaseShare(team="blue", robot=2, credits=[CreditNote(case, "goal", "ball f,c goal f,ft mates"),
                                                             CreditNote(case, "lost")])])
    record = load_learned(str(casebase_path(str(tmp_path), "blue", 1))).records[case]
    assert record.credit.uses == 2 and [c.context for c in record.contexts] == ["ball f,c goal f,ft mates"]
