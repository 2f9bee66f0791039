"""Q-CBR (PAPER.md §2 and §4): the coordinator retrieves a case from its own egocentric view
and tells its teammates, in their own frames, where to go and what to do.

The coordinator builds the problem from what it perceives: the ball's EOPRA_6 label in its own
frame, its teammates' labels (seen, or placed from the team channel, :mod:`team_play`) and the
labels of the opponents in view. It retrieves with Algorithm 1 (:class:`qcbr.retrieval.Retriever`)
and reuses the case with Algorithm 5 (:func:`qcbr.reuse.reuse`): each executor gets, through the
team channel, its target as a label in its own frame (R_ret, its place in the case, reported for
experiments) and the case's actions with every label re-expressed in its frame the same way;
the first of those actions is its run to where the play wants it. Each retrieval is recorded in
the intent (case, time, SimQ, CostQ). Coordinating and executing: :mod:`case_play`.
"""

from __future__ import annotations

import math
from pathlib import Path

import msgspec

from cross.messages import Assignment, RetrievalRecord
from processes.strategies.case_play import CasePlayer, CasePlayParams, Play, fallback_play, timed
from processes.strategies.playbook import SITUATIONS, casebase
from processes.strategies.situation import Situation
from processes.strategies.team_play import heading_point, opponents_seen, pose_of, teammate_seen, wire_action
from qcbr.cases import Problem, WalkTo
from qcbr.eopra import EQ, LABEL_INDEX, label
from qcbr.retrieval import DEFAULT_THRESHOLD, Retriever
from qcbr.reuse import ExecutorView, reuse


class QcbrParams(CasePlayParams, kw_only=True, forbid_unknown_fields=True):
    threshold: float = DEFAULT_THRESHOLD
    matching: str = "best"


class Qcbr(CasePlayer):
    name = "qcbr"

    def __init__(self, params: QcbrParams | None = None) -> None:
        super().__init__(params or QcbrParams())
        path = Path(self.p.situations) if self.p.situations else SITUATIONS
        self.retriever = Retriever(casebase(path), threshold=self.p.threshold, matching=self.p.matching)

    def retrieve(self, s: Situation, ball: tuple[float, float]) -> tuple[Play, RetrievalRecord]:
        mates = [(m, p) for m in s.teammates if not m.fallen and (p := teammate_seen(s, m)) is not None]
        problem = Problem(teammates=tuple(_label(p) for _, p in mates), ball=_label(ball),
                          opponents=tuple(_label(o) for o in opponents_seen(s)))
        found, wall_us, cpu_us = timed(self.retriever.retrieve, problem)
        record = RetrievalRecord(case=found.case_id, time_us=wall_us, cpu_us=cpu_us, sim=found.sim or 0.0,
                                 cost=float(found.cost or 0))
        if found.fallback:
            return fallback_play(s, found.case_id, [m.robot for m, _ in mates]), record
        # Placing teammates needed the pose, so there is one whenever there are executors.
        own = None if s.pose is None else (s.pose.x_m, s.pose.y_m, s.pose.theta_rad)
        views = [ExecutorView(executor_bearing_rad=math.atan2(p[1], p[0]),
                              executor_distance_m=max(math.hypot(*p), 1e-3),
                              coordinator_bearing_rad=_bearing_from(pose_of(m), own)) for m, p in mates]
        reused = reuse(found.case, views, found.assignment)
        receivers = {} if own is None else {"coordinator": own[:2]}
        receiving: dict[tuple[float, float], int] = {}
        for plan in reused.executors:
            mate = mates[plan.teammate][0]
            runs = [a.target for a in plan.actions if isinstance(a, WalkTo) and a.target in LABEL_INDEX]
            point = heading_point(mate, runs[0]) if runs else (mate.x_m, mate.y_m)
            receivers[f"teammate{plan.teammate + 1}"] = point
            receiving[point] = mate.robot
        assignments = [
            Assignment(robot=mates[plan.teammate][0].robot, case=found.case_id, target=plan.target.target,
                       actions=[wire_action(a, receivers) for a in plan.actions])
            for plan in reused.executors
        ]
        coordinator = [wire_action(a, receivers) for a in reused.coordinator_actions]
        return Play(s.tick, found.case_id, coordinator, assignments, receivers=receiving), record


def _label(p: tuple[float, float]) -> str:
    name = label((0.0, 0.0, 0.0), p)
    return "f,vc" if name == EQ else name


def _bearing_from(observer: tuple[float, float, float], target: tuple[float, float, float]) -> float:
    return math.atan2(target[1] - observer[1], target[0] - observer[0]) - observer[2]


def make_qcbr(params) -> Qcbr:
    return Qcbr(msgspec.convert(dict(params), QcbrParams))
