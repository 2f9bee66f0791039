"""A case made from a play that scored without the case base: the scene at its decision, the
actions played (docs/learning-in-play.md).

The play is the reactive one: the coordinator walks to the ball and kicks at goal, its teammates
wait. The case holds both descriptions of the scene, so either method can retrieve it:

- the qualitative problem the strategy built at that decision (its retrieval record's labels, in
  the strategy's frame: the direction of attack for ``qcbr``, the coordinator's body for
  ``qcbr-paper`` and ``metric``);
- its metric twin in the authored frame (blue attacking +x; a team attacking -x is turned by half
  a turn, as :mod:`metric` turns its scene): the ball, the coordinator's pose, the teammates and
  opponents, the playbook's scopes, and as the teammates' targets the points where they stood.

A scene the robot could not place on the field (no pose), or whose record does not match it, makes
no case.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from cross.messages import RetrievalRecord
from processes.field import to_field
from processes.strategies.playbook import BALL_SCOPE_M, OPPONENT_SCOPE_M
from processes.strategies.situation import Situation
from processes.strategies.team_play import opponents_seen
from qcbr.cases import Case, Kick, MetricPart, Problem, Solution, Wait, WalkTo
from qcbr.errors import QcbrError

#: What the reactive play does, as case actions.
COORDINATOR_PLAY = (WalkTo(target="ball"), Kick(target="goal"))
TEAMMATE_PLAY = (Wait(),)


Point = tuple[float, float]


class AuthoredScene(NamedTuple):
    """A coordinator's scene in the authored frame (blue attacking +x): the ball, its own pose,
    the standing teammates and the opponents in view, as a situation of the playbook holds them."""

    ball: Point
    coordinator: tuple[float, float, float]
    teammates: list[Point]
    opponents: list[Point]


def authored_scene(scene: Situation) -> AuthoredScene | None:
    """``scene`` in the authored frame (a team attacking -x is turned by half a turn, as
    :mod:`metric` turns its scene), or ``None`` without a pose or a ball."""
    ball = scene.ball_robot()
    if scene.pose is None or ball is None:
        return None
    pose = (scene.pose.x_m, scene.pose.y_m, scene.pose.theta_rad)
    turn = scene.attack

    def authored(p: Point) -> Point:
        return turn * p[0], turn * p[1]

    theta = pose[2] if turn > 0 else math.remainder(pose[2] + math.pi, math.tau)
    return AuthoredScene(ball=authored(to_field(pose, *ball)), coordinator=(*authored(pose[:2]), theta),
                         teammates=[authored((m.x_m, m.y_m)) for m in scene.teammates if not m.fallen],
                         opponents=[authored(to_field(pose, *o)) for o in opponents_seen(scene)])


def retained_case(case_id: str, scene: Situation, record: RetrievalRecord, frame: str) -> Case | None:
    """The case of the reactive play decided in ``scene`` (explained by ``record``), or ``None``
    when the scene cannot make one; ``frame`` is the frame of the strategy's case base."""
    at = authored_scene(scene)
    if at is None or record.frame != frame or not record.ball:
        return None
    if len(record.teammates) != len(at.teammates) or len(record.opponents) != len(at.opponents):
        return None
    stood = tuple(at.teammates)
    try:
        metric = MetricPart(
            ball=at.ball, coordinator=at.coordinator, teammates=stood, opponents=tuple(at.opponents),
            ball_scope=BALL_SCOPE_M, opponent_scopes=(OPPONENT_SCOPE_M,) * len(at.opponents), targets=stood)
        problem = Problem(teammates=tuple(record.teammates), ball=record.ball, opponents=tuple(record.opponents))
        return Case(id=case_id, problem=problem, metric=metric,
                    solution=Solution(coordinator=COORDINATOR_PLAY, teammates=(TEAMMATE_PLAY,) * len(stood)))
    except (QcbrError, ValueError):  # a label the case format does not take: no case
        return None
