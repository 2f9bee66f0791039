"""Q-CBR (docs/method.md §2 and §4): the coordinator retrieves a case from its own egocentric view
and tells its teammates where to go and what to do.

The coordinator builds the problem from what it perceives: the ball's EOPRA_6 label, its
teammates' labels (seen, or placed from the team channel, :mod:`team_play`) and the labels of the
opponents in view. It retrieves with Algorithm 1 (:class:`qcbr.retrieval.Retriever`) and reuses
the case. Two strategies share this code and differ only in their parameters' defaults:

- ``qcbr-paper``, the method as printed: labels in the coordinator's body frame (``frame =
  "body"``), and Algorithm 5 (:func:`qcbr.reuse.reuse`) for every executor: its target as a
  label in its own frame, through the coordinator, by OPRA_6 composition and triangulation
  (``anchor = "coordinator"``); the first of its actions is its run there.
- ``qcbr``, our strongest: labels oriented along the direction of attack, which the robot's
  localization heading gives (``frame = "attack"``; the body frame while it has no pose), so a
  scene is the same problem whichever way the coordinator happens to face; and each run target
  held as a label seen from the ball, facing the opponent goal (``anchor = "ball"``), placed at
  the ball the coordinator sees, so it needs neither the coordinator's pose nor its heading.

With ``goal = true`` (off by default in both) the problem also holds the opponent goal's centre,
labelled from the robot's localization pose in the labelling frame, and so does every case
(:attr:`qcbr.cases.Problem.goal`): a scene near the byline is no longer the kick-off. Without a
pose there is no goal object; such a problem matches no case of a goal case base and gets the
reactive play (as it does today anyway: without a pose no teammate can be placed either).

Retrieval stays qualitative in both. Each retrieval is recorded with its explanation in the intent
(:class:`cross.messages.RetrievalRecord`). Coordinating and executing: :mod:`case_play`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Literal

import msgspec

from cross.messages import Action, Assignment, FieldPoint, RetrievalRecord, WalkToAction
from processes.field import HALF_LENGTH_M, to_robot
from processes.strategies.case_play import CasePlayer, CasePlayParams, Play, fallback_play, timed
from processes.strategies.playbook import SITUATIONS, casebase
from processes.strategies.situation import Situation
from processes.strategies.team_play import heading_point, opponents_seen, pose_of, teammate_seen, wire_action
from qcbr.cases import CaseBase, Problem, WalkTo
from qcbr.eopra import EQ, LABEL_INDEX, label, label_point
from qcbr.retrieval import DEFAULT_THRESHOLD, Retrieval, Retriever
from qcbr.reuse import ExecutorView, reuse

#: The threshold of ``qcbr``, chosen by goal rate on the training scenes (docs/qcbr-variants.md).
TUNED_THRESHOLD = 0.6


class QcbrParams(CasePlayParams, kw_only=True, forbid_unknown_fields=True):
    threshold: float = TUNED_THRESHOLD
    matching: Literal["best", "fixed"] = "best"
    frame: Literal["body", "attack"] = "attack"
    anchor: Literal["coordinator", "ball"] = "ball"
    goal: bool = False  # the opponent goal as an object of the problem (docs/qcbr-variants.md)
    # Retrievals of this many recent problems are kept and a repeated problem answered from them
    # (qcbr.retrieval, "memo"): the same decisions, sooner; 0 scores every problem afresh.
    retrieval_memo: Annotated[int, msgspec.Meta(ge=0, le=100_000)] = 256


#: What ``qcbr-paper`` changes in :class:`QcbrParams`: the method as the paper prints it.
PAPER = {"threshold": DEFAULT_THRESHOLD, "frame": "body", "anchor": "coordinator"}


class Qcbr(CasePlayer):
    def __init__(self, params: QcbrParams | None = None, name: str = "qcbr") -> None:
        super().__init__(params or QcbrParams())
        self.name = name
        path = Path(self.p.situations) if self.p.situations else SITUATIONS
        self.retriever = Retriever(casebase(path, self.p.frame, self.p.anchor, self.p.goal),
                                   threshold=self.p.threshold, matching=self.p.matching,
                                   memo=self.p.retrieval_memo)

    def retrieve(self, s: Situation, ball: tuple[float, float]) -> tuple[Play, RetrievalRecord]:
        turn, frame = self._turn(s)
        c, si = math.cos(turn), math.sin(turn)

        def seen(p: tuple[float, float]) -> tuple[float, float]:
            return c * p[0] - si * p[1], si * p[0] + c * p[1]

        mates = [(m, seen(p)) for m in s.teammates if not m.fallen and (p := teammate_seen(s, m)) is not None]
        problem = Problem(teammates=tuple(_label(p) for _, p in mates), ball=_label(seen(ball)),
                          opponents=tuple(_label(seen(o)) for o in opponents_seen(s)), goal=self._goal(s, seen))
        found, wall_us, cpu_us = timed(self.retriever.retrieve, problem, self.context(s))
        record = self._explain(found, problem, [m.robot for m, _ in mates], frame, wall_us, cpu_us)
        if found.fallback:
            return fallback_play(s, found.case_id, [m.robot for m, _ in mates]), record
        if self.p.anchor == "ball":
            return self._reuse_at_ball(s, found, [m for m, _ in mates]), record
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

    def _turn(self, s: Situation) -> tuple[float, str]:
        """The angle from the robot's frame to the labelling frame, and that frame's name."""
        if self.p.frame == "body" or s.pose is None:
            return 0.0, "body"
        attack_heading = 0.0 if s.attack > 0 else math.pi
        return s.pose.theta_rad - attack_heading, "attack"

    def _goal(self, s: Situation, seen) -> str | None:
        """The label of the opponent goal's centre in the labelling frame (``seen`` turns a point of
        the robot's frame into it), from the localization pose; ``None`` when not asked or posed."""
        if not self.p.goal or s.pose is None:
            return None
        return _label(seen(to_robot((s.pose.x_m, s.pose.y_m, s.pose.theta_rad), s.attack * HALF_LENGTH_M, 0.0)))

    def _reuse_at_ball(self, s: Situation, found: Retrieval, mates) -> Play:
        """Each executor's run to its place seen from the ball (facing the opponent goal), put at
        the ball the coordinator sees; passes go to those places."""
        ball = s.ball_field()  # None only without a pose, and then there are no executors
        players = list(found.assignment.teammates) if found.assignment else list(range(len(mates)))

        def at_ball(target: str) -> tuple[float, float]:
            x, y = label_point(target)
            return ball[0] + s.attack * x, ball[1] + s.attack * y

        receivers = {} if s.pose is None else {"coordinator": (s.pose.x_m, s.pose.y_m)}
        receiving: dict[tuple[float, float], int] = {}
        for slot, player in enumerate(players):
            runs = [a.target for a in found.case.solution.teammates[slot] if isinstance(a, WalkTo) and a.anchor == "ball"]
            point = at_ball(runs[0]) if runs else (mates[player].x_m, mates[player].y_m)
            receivers[f"teammate{slot + 1}"] = point
            receiving[point] = mates[player].robot

        def wire(action) -> Action:
            if isinstance(action, WalkTo) and action.anchor == "ball":
                x, y = at_ball(action.target)
                return WalkToAction(target=FieldPoint(x_m=x, y_m=y))
            return wire_action(action, receivers)

        assignments = []
        for slot, player in enumerate(players):
            point = receivers[f"teammate{slot + 1}"]
            assignments.append(Assignment(robot=mates[player].robot, case=found.case_id, target_x_m=point[0],
                                          target_y_m=point[1],
                                          actions=[wire(a) for a in found.case.solution.teammates[slot]]))
        coordinator = [wire(a) for a in found.case.solution.coordinator]
        return Play(s.tick, found.case_id, coordinator, assignments, receivers=receiving)

    def _explain(self, found: Retrieval, problem: Problem, robots: list[int], frame: str,
                 wall_us: float, cpu_us: float) -> RetrievalRecord:
        at = 0 if found.fallback else 1  # the best case the reactive play outweighed, or the second
        runner = found.ranking[at] if len(found.ranking) > at else None
        if found.fallback and found.ranking:
            reason = "the reactive play: worth more here than each case weighed"
        elif found.fallback:
            reason = f"no case of this shape with SimQ > {self.p.threshold:g}: the reactive play"
        elif found.sim == 1.0:
            reason = "SimQ = 1: returned at once"
        else:
            reason = f"the lowest CostQ of the cases with SimQ > {self.p.threshold:g}"
        if problem.goal is not None:  # the record has no field for it (cross.messages)
            reason += f" (goal seen at {problem.goal})"
        slots = [] if found.assignment is None else [robots[p] for p in found.assignment.teammates]
        return RetrievalRecord(
            case=found.case_id, time_us=wall_us, cpu_us=cpu_us, sim=found.sim or 0.0, cost=float(found.cost or 0),
            dist=float(found.dist or 0), fallback=found.fallback, reason=reason, robots=slots,
            runner_up=runner.id if runner else "", runner_up_sim=runner.sim if runner else 0.0,
            runner_up_cost=float(runner.cost) if runner else 0.0, frame=frame, ball=problem.ball,
            teammates=list(problem.teammates), opponents=list(problem.opponents))

    def use_casebase(self, base: CaseBase) -> None:
        """Retrieve from ``base`` from now on (a learning robot's usable cases); the play under
        way goes on."""
        self.retriever = Retriever(base, threshold=self.p.threshold, matching=self.p.matching,
                                   memo=self.p.retrieval_memo)


def _label(p: tuple[float, float]) -> str:
    name = label((0.0, 0.0, 0.0), p)
    return "f,vc" if name == EQ else name


def _bearing_from(observer: tuple[float, float, float], target: tuple[float, float, float]) -> float:
    return math.atan2(target[1] - observer[1], target[0] - observer[0]) - observer[2]


def make_qcbr(params) -> Qcbr:
    return Qcbr(msgspec.convert(dict(params), QcbrParams))


def make_qcbr_paper(params) -> Qcbr:
    return Qcbr(msgspec.convert({**PAPER, **dict(params)}, QcbrParams), name="qcbr-paper")
