"""Q-CBR (PAPER.md §2 and §4): the coordinator retrieves a case from its own egocentric view
and tells its teammates, in their own frames, where to go and what to do.

The coordinator builds the problem from what it perceives: the ball's EOPRA_6 label in its own
frame, its teammates' labels (seen, or placed from the team channel, :mod:`team_play`) and the
labels of the opponents in view. It retrieves (Algorithm 1, :class:`qcbr.retrieval.Retriever`)
every ``retrieve_every_s`` and keeps the play in between, then reuses the case (Algorithm 5,
:func:`qcbr.reuse.reuse`): each executor gets its target as a label in its own frame and the
case's actions with labels re-expressed the same way, through the team channel. (The target is
R_ret, the executor's place in the case, reported for experiments; the executor acts on the
case's actions, whose first is its run to where the play wants it.) No candidate
gives the reactive case: the coordinator plays the ball as the reactive agent does and the
others wait. Each retrieval is recorded in the intent (case, time, SimQ, CostQ).

Executors follow the coordinator's latest assignment; robots without one stand and watch the
ball.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import msgspec

from cross.messages import Action, Assignment, Intent, RetrievalRecord
from processes.strategies.playbook import SITUATIONS, casebase
from processes.strategies.reactive import Reactive
from processes.strategies.situation import Situation, intent
from processes.strategies.team_play import (
    heading_point, next_action, opponents_seen, pose_of, teammate_seen, wire_action,
)
from qcbr.cases import Problem, WalkTo
from qcbr.eopra import EQ, LABEL_INDEX, label
from qcbr.retrieval import DEFAULT_THRESHOLD, Retriever
from qcbr.reuse import ExecutorView, reuse


class QcbrParams(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    threshold: float = DEFAULT_THRESHOLD
    matching: str = "best"
    retrieve_every_s: float = 1.0
    reach_m: float = 0.6  # the ball this close: play the ball action
    pass_ready_m: float = 0.5  # pass once the receiver is this close to where it runs ...
    pass_wait_s: float = 3.0  # ... or once the play is this old
    period_s: float = 0.05
    situations: str = ""  # another authored list instead of the shipped one


@dataclass
class Play:
    """The case the coordinator is playing, since ``tick``."""

    tick: int
    case: str
    coordinator_actions: list[Action]
    assignments: list[Assignment]
    fallback: bool
    receivers: dict[tuple[float, float], int] = None  # a pass's field point -> the receiving robot


class Qcbr:
    name = "qcbr"

    def __init__(self, params: QcbrParams | None = None) -> None:
        self.p = params or QcbrParams()
        path = Path(self.p.situations) if self.p.situations else SITUATIONS
        self.retriever = Retriever(casebase(path), threshold=self.p.threshold, matching=self.p.matching)
        self.reactive = Reactive()
        self.every_ticks = max(1, round(self.p.retrieve_every_s / self.p.period_s))
        self.reset()

    def reset(self) -> None:
        self.play: Play | None = None

    def decide(self, s: Situation) -> Intent:
        if not s.playing:
            return intent(self.name, "wait")
        if s.is_coordinator:
            return self._coordinate(s)
        self.play = None
        if s.assignment is not None and s.assignment.actions:
            chosen = next_action(list(s.assignment.actions), s, self.p.reach_m)
            return Intent(strategy=self.name, action=chosen, case=s.assignment.case)
        return intent(self.name, "wait" if s.ball_robot() is not None else "search_ball")

    def _coordinate(self, s: Situation) -> Intent:
        ball = s.ball_robot()
        if ball is None:
            self.play = None
            return intent(self.name, "search_ball")
        record = None
        if self.play is None or s.tick - self.play.tick >= self.every_ticks:
            record = self._retrieve(s, ball)
        play = self.play
        if play.fallback:
            reactive = self.reactive.decide(s)
            return Intent(strategy=self.name, action=reactive.action, case=play.case, retrieval=record,
                          assignments=play.assignments)
        chosen = next_action(play.coordinator_actions, s, math.inf)  # the coordinator plays the ball
        if chosen.action == "pass" and not self._receiver_ready(s, play, chosen):
            chosen = Action(action="walk_to", target="ball")  # wait at the ball for the run
        return Intent(strategy=self.name, action=chosen, case=play.case, retrieval=record,
                      assignments=play.assignments)

    def _receiver_ready(self, s: Situation, play: Play, chosen: Action) -> bool:
        """Whether the pass can go: the receiver is near its point, or has had time to get there."""
        if s.tick - play.tick >= round(self.p.pass_wait_s / self.p.period_s):
            return True
        robot = (play.receivers or {}).get((chosen.x_m, chosen.y_m))
        mate = next((m for m in s.teammates if m.robot == robot), None)
        return mate is None or math.hypot(mate.x_m - chosen.x_m, mate.y_m - chosen.y_m) <= self.p.pass_ready_m

    def _retrieve(self, s: Situation, ball: tuple[float, float]) -> RetrievalRecord:
        mates = [(m, p) for m in s.teammates if not m.fallen and (p := teammate_seen(s, m)) is not None]
        problem = Problem(teammates=tuple(_label(p) for _, p in mates), ball=_label(ball),
                          opponents=tuple(_label(o) for o in opponents_seen(s)))
        start = time.perf_counter()
        found = self.retriever.retrieve(problem)
        elapsed_us = (time.perf_counter() - start) * 1e6
        record = RetrievalRecord(case=found.case_id, time_us=elapsed_us, sim=found.sim or 0.0,
                                 cost=float(found.cost or 0))
        if found.fallback:
            waits = [Assignment(robot=m.robot, case=found.case_id, actions=[Action(action="wait")]) for m, _ in mates]
            self.play = Play(s.tick, found.case_id, [], waits, fallback=True)
            return record
        own = (s.pose.x_m, s.pose.y_m, s.pose.theta_rad)  # placing teammates needed the pose
        views = [ExecutorView(executor_bearing_rad=math.atan2(p[1], p[0]), executor_distance_m=max(math.hypot(*p), 1e-3),
                              coordinator_bearing_rad=_bearing_from(pose_of(m), own)) for m, p in mates]
        reused = reuse(found.case, views, found.assignment)
        receivers = {"coordinator": own[:2]}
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
        self.play = Play(s.tick, found.case_id, [wire_action(a, receivers) for a in reused.coordinator_actions],
                         assignments, fallback=False, receivers=receiving)
        return record


def _label(p: tuple[float, float]) -> str:
    name = label((0.0, 0.0, 0.0), p)
    return "f,vc" if name == EQ else name


def _bearing_from(observer: tuple[float, float, float], target: tuple[float, float, float]) -> float:
    return math.atan2(target[1] - observer[1], target[0] - observer[0]) - observer[2]


def make_qcbr(params) -> Qcbr:
    return Qcbr(msgspec.convert(dict(params), QcbrParams))

