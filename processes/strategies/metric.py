"""The metric CBR of Ros et al. (docs/method.md §5): retrieval on localized global positions.

The coordinator describes the scene in the field frame as its localization gives it: the ball
(its own percept through its pose), its own pose, its teammates' poses from the team channel and
the opponents in view (through its pose). Plays are authored for the team attacking +x, so a
team attacking -x turns its scene by half a turn first and its answers back. Retrieval is
:class:`qcbr.metric.MetricRetriever`; reuse moves the case with the ball's displacement, as Ros et
al. adapt it: each teammate's run goes to the field point the case stores for it, moved the same
way (``targets = "stored"``, as Ros et al. store positions; ``"labels"``: the point its label
names from the moved case coordinator), and every other label of the case becomes the field point
it names from the moved case coordinator, so executors get metric targets. The rest (keeping the
play, holding a pass, executing, falling back to the reactive play) is :mod:`case_play`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import msgspec

from cross.messages import Action, Assignment, FieldPoint, RetrievalRecord, WalkToAction
from processes.field import to_field
from processes.strategies.case_play import CasePlayer, CasePlayParams, Play, fallback_play, timed
from processes.strategies.playbook import SITUATIONS, casebase
from processes.strategies.situation import Situation
from processes.strategies.team_play import aimed, field_target, opponents_seen, wire_action
from qcbr import cases as qc
from qcbr.eopra import LABEL_INDEX, label_point
from qcbr.metric import CLEARANCE_M, MetricRetriever

#: The cost threshold the strategy plays with, chosen by goal rate on the training scenes like
#: Q-CBR's threshold (docs/qcbr-variants.md); Ros et al.'s recalled value is qcbr.metric.COST_THRESHOLD_M.
TUNED_COST_THRESHOLD_M = 2.5


class MetricParams(CasePlayParams, kw_only=True, forbid_unknown_fields=True):
    cost_threshold_m: float = TUNED_COST_THRESHOLD_M
    clearance_m: float = CLEARANCE_M
    targets: Literal["stored", "labels"] = "stored"


class Metric(CasePlayer):
    name = "metric"

    def __init__(self, params: MetricParams | None = None) -> None:
        super().__init__(params or MetricParams())
        path = Path(self.p.situations) if self.p.situations else SITUATIONS
        self.retriever = MetricRetriever(casebase(path), cost_threshold_m=self.p.cost_threshold_m,
                                         clearance_m=self.p.clearance_m)

    def retrieve(self, s: Situation, ball: tuple[float, float]) -> tuple[Play, RetrievalRecord]:
        mates = [m for m in s.teammates if not m.fallen]
        if s.pose is None:  # the metric method has nothing to reason on without localization
            return fallback_play(s, "reactive", [m.robot for m in mates]), RetrievalRecord(case="reactive", time_us=0.0)
        frame = _Frame(s.attack, (s.pose.x_m, s.pose.y_m, s.pose.theta_rad))
        scene = qc.MetricScene(
            ball=frame.authored(to_field(frame.pose, *ball)),
            coordinator=(*frame.authored(frame.pose[:2]), frame.pose[2] + (0.0 if frame.turn > 0 else math.pi)),
            teammates=tuple(frame.authored((m.x_m, m.y_m)) for m in mates),
            opponents=tuple(frame.authored(to_field(frame.pose, *o)) for o in opponents_seen(s)),
        )
        found, wall_us, cpu_us = timed(self.retriever.retrieve, scene, self.context(s))
        record = _explain(found, scene, [m.robot for m in mates], self.p.cost_threshold_m, wall_us, cpu_us)
        if found.fallback:
            return fallback_play(s, found.case.id, [m.robot for m in mates]), record
        return self._play(s, found, scene, frame, mates), record

    def _play(self, s: Situation, found, scene: qc.MetricScene, frame: _Frame, mates: list) -> Play:
        """The retrieved case's play, adapted by the ball's displacement from the case's.

        Long because it is one adaptation read top to bottom (targets, receivers, each player's
        actions), whose pieces all share the moved case frame."""
        case = found.case
        dx, dy = scene.ball[0] - case.metric.ball[0], scene.ball[1] - case.metric.ball[1]
        cx, cy, ct = case.metric.coordinator
        moved = (cx + dx, cy + dy, ct)

        def field_point(target: str) -> tuple[float, float]:
            return frame.authored(to_field(moved, *label_point(target)))  # a half turn is its own inverse

        runs = [[a.target for a in acts if isinstance(a, qc.WalkTo) and a.target in LABEL_INDEX]
                for acts in case.solution.teammates]
        players = found.teammates or ()
        stored = case.metric.targets if self.p.targets == "stored" else ()
        receivers = {"coordinator": frame.pose[:2]}
        for slot, player in enumerate(players):  # where each teammate runs to, to receive a pass
            if stored:
                receivers[f"teammate{slot + 1}"] = frame.authored((stored[slot][0] + dx, stored[slot][1] + dy))
            else:
                receivers[f"teammate{slot + 1}"] = field_point(runs[slot][0]) if runs[slot] else \
                    (mates[player].x_m, mates[player].y_m)
        receiving = {receivers[f"teammate{slot + 1}"]: mates[player].robot for slot, player in enumerate(players)}

        def wire(action: qc.CaseAction) -> Action:
            target = getattr(action, "target", None)
            if target in LABEL_INDEX:
                x, y = field_point(target)
                return aimed(action, FieldPoint(x_m=x, y_m=y))
            return wire_action(action, receivers)

        assignments = []
        for slot, player in enumerate(players):
            actions = [wire(a) for a in case.solution.teammates[slot]]
            if stored and runs[slot]:  # the run goes to the stored point, not to its label's
                run = next(i for i, a in enumerate(actions) if isinstance(a, WalkToAction) and field_target(a))
                point = receivers[f"teammate{slot + 1}"]
                actions[run] = WalkToAction(target=FieldPoint(x_m=point[0], y_m=point[1]))
            first = next((t for t in map(field_target, actions) if t is not None), None)
            assignments.append(Assignment(robot=mates[player].robot, case=case.id, actions=actions,
                                          target_x_m=first.x_m if first else None,
                                          target_y_m=first.y_m if first else None))
        coordinator = [wire(a) for a in case.solution.coordinator]
        return Play(s.tick, case.id, coordinator, assignments, receivers=receiving)

    def use_casebase(self, base: qc.CaseBase) -> None:
        """Retrieve from ``base`` from now on (a learning robot's usable cases); the play under
        way goes on."""
        self.retriever = MetricRetriever(base, cost_threshold_m=self.p.cost_threshold_m,
                                         clearance_m=self.p.clearance_m)


@dataclass(frozen=True)
class _Frame:
    """The authored frame of the case base: the field as it is (``turn`` +1), or turned by half
    a turn (-1) when this team attacks the other way; ``pose`` is the coordinator's on the field."""

    turn: int
    pose: tuple[float, float, float]

    def authored(self, p: tuple[float, float]) -> tuple[float, float]:
        return self.turn * p[0], self.turn * p[1]


def _explain(found, scene: qc.MetricScene, robots: list[int], threshold_m: float, wall_us: float,
             cpu_us: float) -> RetrievalRecord:
    """The retrieval's record and explanation; the problem's labels are the scene seen from the
    coordinator, for a reader to compare with Q-CBR's."""
    at = 0 if found.fallback else 1  # the best case the reactive play outweighed, or the second
    runner = found.ranking[at] if len(found.ranking) > at else None
    if found.fallback and found.ranking:
        reason = "the reactive play: worth more here than each case weighed"
    elif found.fallback:
        reason = (f"no case whose ball and opponents' ellipses, cost (<= {threshold_m:g} m) and free path "
                  "fit: the reactive play")
    else:
        reason = "the lowest adaptation cost of the applicable cases"
    problem = scene.problem()
    return RetrievalRecord(
        case=found.case.id, time_us=wall_us, cpu_us=cpu_us, sim=found.sim or 0.0, cost=found.cost_m or 0.0,
        fallback=found.fallback, reason=reason, robots=[robots[p] for p in found.teammates or ()],
        runner_up=runner.id if runner else "", runner_up_sim=runner.sim if runner else 0.0,
        runner_up_cost=runner.cost_m if runner else 0.0, frame="field", ball=problem.ball,
        teammates=list(problem.teammates), opponents=list(problem.opponents))


def make_metric(params) -> Metric:
    return Metric(msgspec.convert(dict(params), MetricParams))
