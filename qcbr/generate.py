"""Seeded synthetic scenes and case bases of any size, for tests, demos and benchmarks.

A scene is drawn on the 9 x 6 m field: the coordinator anywhere (heading uniform), the ball within
:data:`BALL_RANGE_M` of it (it is the coordinator because it is closest to the ball), teammates and
opponents within :data:`OBJECT_RANGE_M`. Its qualitative problem is computed from the geometry with
the classifiers of :mod:`qcbr.eopra` (as :func:`~qcbr.eopra.label` does), so the qualitative and
metric descriptions of a case always agree and the two retrievals compare on the same data. Every draw comes from the ``numpy.random.Generator`` given.
"""

from __future__ import annotations

import math

import numpy as np

from qcbr.cases import (Case, CaseBase, Kick, MetricPart, MetricScene, Pass, Problem, Solution,
                        Turn, Wait, WalkTo)
from qcbr.eopra import LABELS, TOLERANCE_RAD, distance_class, region_of_sector, sector

FIELD_HALF_LENGTH_M = 4.5
FIELD_HALF_WIDTH_M = 3.0
BALL_RANGE_M = (0.15, 2.0)
OBJECT_RANGE_M = (0.2, 4.0)
OPPONENT_GOAL = (FIELD_HALF_LENGTH_M, 0.0)
#: Scope half-axes drawn per case (uniform in these ranges, metres): the ball's ellipse is longer
#: along the field than across it, as in Ros et al.
BALL_SCOPE_M = ((0.4, 0.9), (0.3, 0.6))
OPPONENT_SCOPE_M = (0.3, 0.6)
PASS_PROBABILITY = 0.3

_CANONICAL = {name: name for name in LABELS}  # share one str object per label across cases


def random_scenes(
    n: int, rng: np.random.Generator, teammates: int = 1, opponents: int = 2
) -> list[tuple[Problem, MetricScene]]:
    """``n`` random scenes, each as its qualitative problem and its metric description.

    Teammates and opponents are drawn within :data:`OBJECT_RANGE_M` of the coordinator (so that
    every distance class occurs), then kept on the field.
    """
    lx, ly = FIELD_HALF_LENGTH_M, FIELD_HALF_WIDTH_M
    k = 1 + teammates + opponents  # the ball, then teammates, then opponents
    coord = np.column_stack([rng.uniform(-lx, lx, n), rng.uniform(-ly, ly, n),
                             rng.uniform(-math.pi, math.pi, n)])
    r = np.column_stack([rng.uniform(*BALL_RANGE_M, (n, 1)), rng.uniform(*OBJECT_RANGE_M, (n, k - 1))])
    a = rng.uniform(-math.pi, math.pi, (n, k))
    xy = np.stack([np.clip(coord[:, :1] + r * np.cos(a), -lx, lx),
                   np.clip(coord[:, 1:2] + r * np.sin(a), -ly, ly)], -1)
    # Labels from the geometry: the bearing relative to the heading, then eopra's own classifiers.
    rel = xy - coord[:, None, :2]
    dist = np.hypot(rel[..., 0], rel[..., 1]).tolist()
    bearing = (np.arctan2(rel[..., 1], rel[..., 0]) - coord[:, 2:3]).tolist()
    points = xy.tolist()
    out = []
    for i in range(n):
        names = [_label(d, b) for d, b in zip(dist[i], bearing[i])]
        pts = [tuple(p) for p in points[i]]
        problem = Problem(teammates=tuple(names[1:1 + teammates]), ball=names[0],
                          opponents=tuple(names[1 + teammates:]))
        scene = MetricScene(ball=pts[0], coordinator=tuple(coord[i].tolist()),
                            teammates=tuple(pts[1:1 + teammates]), opponents=tuple(pts[1 + teammates:]))
        out.append((problem, scene))
    return out


def generate_casebase(
    n: int, rng: np.random.Generator, teammates: int = 1, opponents: int = 2, prefix: str = "g"
) -> CaseBase:
    """A case base of ``n`` random cases with ids ``{prefix}1..{prefix}n`` and metric parts.

    The coordinator walks to the ball and kicks it at the goal, or passes it to the first teammate
    (probability :data:`PASS_PROBABILITY`); teammates face the ball and wait.
    """
    scenes = random_scenes(n, rng, teammates, opponents)
    passes = rng.random(n) < PASS_PROBABILITY if teammates else np.zeros(n, bool)
    ball_tau = np.column_stack([rng.uniform(*BALL_SCOPE_M[0], n), rng.uniform(*BALL_SCOPE_M[1], n)])
    opp_tau = rng.uniform(*OPPONENT_SCOPE_M, (n, opponents, 2))
    mate_plan = (Turn(target="ball"), Wait())
    kick = Solution(coordinator=(WalkTo(target="ball"), Kick(target="goal")),
                    teammates=(mate_plan,) * teammates)
    give = Solution(coordinator=(WalkTo(target="ball"), Pass(to="teammate1")),
                    teammates=(mate_plan,) * teammates)
    cases = []
    for i, (problem, scene) in enumerate(scenes):
        target = scene.teammates[0] if passes[i] else OPPONENT_GOAL
        metric = MetricPart(ball=scene.ball, coordinator=scene.coordinator,
                            teammates=scene.teammates, opponents=scene.opponents,
                            ball_scope=tuple(ball_tau[i].tolist()),
                            opponent_scopes=tuple(tuple(t) for t in opp_tau[i].tolist()),
                            ball_target=target)
        cases.append(Case(id=f"{prefix}{i + 1}", problem=problem,
                          solution=give if passes[i] else kick, metric=metric))
    return CaseBase(cases=tuple(cases))


def _label(distance_m: float, bearing_rad: float) -> str:
    if distance_m <= TOLERANCE_RAD:  # drawn on the coordinator itself: call it very close in front
        return "f,vc"
    return _CANONICAL[f"{region_of_sector(sector(bearing_rad))},{distance_class(distance_m)}"]
