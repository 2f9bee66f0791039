"""The metric baseline of Ros et al. as a plain loop over the cases (``float64``), for tests.

Same method, constants and ranking as :class:`qcbr.metric.MetricRetriever`; see :mod:`qcbr.metric`.
"""

from __future__ import annotations

import math
from itertools import permutations

from qcbr.cases import CaseBase, MetricScene
from qcbr.metric import (CLEARANCE_M, COST_THRESHOLD_M, MetricRanked, MetricRetrieval,
                         check_metric_parameters, metric_fallback, require_metric)
from qcbr.retrieval import DEFAULT_TOP, check_top


def metric_retrieve_reference(casebase: CaseBase, scene: MetricScene,
                              cost_threshold_m: float = COST_THRESHOLD_M,
                              clearance_m: float = CLEARANCE_M,
                              top: int = DEFAULT_TOP) -> MetricRetrieval:
    """The Ros et al. retrieval of :mod:`qcbr.metric`, one case at a time."""
    check_metric_parameters(cost_threshold_m, clearance_m)
    check_top(top)
    require_metric(casebase)
    shape = (len(scene.teammates), len(scene.opponents))
    found = []
    for i, case in enumerate(casebase.cases):
        m = case.metric
        assert m is not None
        if (len(m.teammates), len(m.opponents)) != shape:
            continue
        dx, dy = scene.ball[0] - m.ball[0], scene.ball[1] - m.ball[1]
        q = (dx / m.ball_scope[0]) ** 2 + (dy / m.ball_scope[1]) ** 2
        if not q < 1.0:
            continue
        if not all(any(((px - ox - dx) / tx) ** 2 + ((py - oy - dy) / ty) ** 2 <= 1.0
                       for px, py in scene.opponents)
                   for (ox, oy), (tx, ty) in zip(m.opponents, m.opponent_scopes)):
            continue
        cx, cy = m.coordinator[0] + dx, m.coordinator[1] + dy
        walk = [[math.hypot(p[0] - (tx + dx), p[1] - (ty + dy)) for p in scene.teammates]
                for tx, ty in m.teammates]
        v = len(walk)
        perm = min(permutations(range(v)), key=lambda pm: sum(walk[s][pm[s]] for s in range(v)))
        cost = math.hypot(scene.coordinator[0] - cx, scene.coordinator[1] - cy)
        cost += sum(walk[s][perm[s]] for s in range(v))
        if not cost <= cost_threshold_m:
            continue
        if m.ball_target is not None and not _path_clear(scene, (m.ball_target[0] + dx,
                                                                 m.ball_target[1] + dy), clearance_m):
            continue
        found.append((cost, q, i, perm))
    if not found:
        return metric_fallback(scene)
    found.sort(key=lambda f: f[:3])
    cases = casebase.cases
    ranking = tuple(MetricRanked(id=cases[i].id, sim=math.exp(-q), cost_m=cost)
                    for cost, q, i, _ in found[: max(top, 1)])
    cost, q, i, perm = found[0]
    return MetricRetrieval(case=cases[i], fallback=False, sim=ranking[0].sim, cost_m=cost,
                           teammates=perm, ranking=ranking[:top])


def _path_clear(scene: MetricScene, target: tuple[float, float], clearance_m: float) -> bool:
    bx, by = scene.ball
    sx, sy = target[0] - bx, target[1] - by
    length2 = sx * sx + sy * sy
    for px, py in scene.opponents:
        wx, wy = px - bx, py - by
        t = min(1.0, max(0.0, (wx * sx + wy * sy) / max(length2, 1e-12)))
        if math.hypot(wx - t * sx, wy - t * sy) <= clearance_m:
            return False
    return True
