"""The metric CBR baseline of Ros et al. (Artificial Intelligence 173, 2009), as docs/method.md §5 states it.

Use::

    retriever = MetricRetriever(casebase)          # every case needs its ``metric`` part
    result = retriever.retrieve(scene)             # scene: a MetricScene from localization

A case (of the scene's shape) is *applicable* when all of these hold, with ``d`` the displacement
from the case's ball to the scene's ball:

1. **Ball**: the Gaussian similarity ``exp(-((dx/tau_x)^2 + (dy/tau_y)^2))`` exceeds ``e^-1``, i.e.
   the scene's ball lies strictly inside the case's ball ellipse.
2. **Opponents**: every opponent of the case, moved by ``d``, has some opponent of the scene inside
   its ellipse (boundary included).
3. **Cost**: adaptation moves the case's robots by ``d``; the cost is the summed Euclidean distance
   from the coordinator and from each teammate to its adapted position, teammates assigned by the
   cheapest permutation; it must not exceed ``cost_threshold_m``.
4. **Free path**: no scene opponent is within ``clearance_m`` of the ball's path in the case, the
   segment from the scene's ball to the case's ``ball_target`` moved by ``d`` (skipped when the
   case has no target).

Applicable cases are ranked by cost ascending, ball similarity descending, then case-base order;
none gives the reactive case. A learning robot's retriever plays the worthiest of the ranking's
first cases instead (:attr:`MetricRetriever.prefer`, :mod:`qcbr.preference`), as the qualitative
one does. Constants chosen here ([ours] where the paper does not say):

- :data:`COST_THRESHOLD_M` = 1.5 m, the value docs/method.md recalls, applied to the summed cost.
- :data:`CLEARANCE_M` = 0.25 m: a robot's radius (0.13 m in the original simulator) plus the
  ball's (0.07-0.09 m) and a few centimetres of margin.

Vectorisation mirrors the qualitative retriever's care: the case base is packed once by shape into
contiguous ``float32`` columns (inverse half-axes precomputed), the cheap ball test runs over all
cases, and the other tests only over the cases it keeps. :mod:`qcbr.metric_reference` is the same
method as a plain loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import permutations
from typing import Optional

import msgspec
import numpy as np

from qcbr.cases import Case, CaseBase, MetricScene
from qcbr.errors import QcbrError
from qcbr.preference import Preference
from qcbr.retrieval import DEFAULT_TOP, check_top, reactive_case

COST_THRESHOLD_M = 1.5
CLEARANCE_M = 0.25


class MetricRanked(msgspec.Struct, frozen=True):
    """One applicable case of the ranking."""

    id: str
    sim: float
    cost_m: float


class MetricRetrieval(msgspec.Struct, frozen=True):
    """The outcome of one metric retrieval; ``teammates[s]`` is the scene teammate that takes the
    place of the case's teammate ``s``. ``fallback`` means the reactive case (``ranking`` then
    empty, or the candidates the reactive play outweighed, as :class:`qcbr.retrieval.Retrieval`)."""

    case: Case
    fallback: bool
    sim: Optional[float]
    cost_m: Optional[float]
    teammates: Optional[tuple[int, ...]]
    ranking: tuple[MetricRanked, ...]


def metric_fallback(scene: MetricScene) -> MetricRetrieval:
    """The MetricRetrieval of the reactive case."""
    return MetricRetrieval(case=reactive_case(scene.problem()), fallback=True, sim=None, cost_m=None,
                           teammates=None, ranking=())


def check_metric_parameters(cost_threshold_m: float, clearance_m: float) -> None:
    """QcbrError unless both are finite and non-negative."""
    for name, value in (("cost threshold", cost_threshold_m), ("clearance", clearance_m)):
        if not (np.isfinite(value) and value >= 0):
            raise QcbrError(f"{name} must be a non-negative number of metres, got {value!r}")


def require_metric(casebase: CaseBase) -> None:
    """QcbrError naming the first case that has no metric part."""
    for i, case in enumerate(casebase.cases):
        if case.metric is None:
            raise QcbrError(f"case {case.id!r} (cases[{i}]) has no metric part, which the metric "
                            f"baseline needs")


@dataclass(frozen=True)
class MetricBlock:
    """The cases of one shape as ``float32`` columns (``(N,)`` or ``(N, v)`` / ``(N, k)``)."""

    index: np.ndarray
    ball: np.ndarray         # (2, N)
    ball_inv_tau: np.ndarray  # (2, N)
    coordinator: np.ndarray   # (2, N)
    teammates: np.ndarray     # (2, v, N)
    opponents: np.ndarray     # (2, k, N)
    opp_inv_tau: np.ndarray   # (2, k, N)
    target: np.ndarray        # (2, N), NaN without a target

    @property
    def nbytes(self) -> int:
        return sum(a.nbytes for a in (self.index, self.ball, self.ball_inv_tau, self.coordinator,
                                      self.teammates, self.opponents, self.opp_inv_tau, self.target))


def pack_metric(casebase: CaseBase) -> dict[tuple[int, int], MetricBlock]:
    """Pack the metric parts by shape, once."""
    require_metric(casebase)
    by_shape: dict[tuple[int, int], list[int]] = {}
    for i, case in enumerate(casebase.cases):
        by_shape.setdefault(case.problem.shape, []).append(i)
    out = {}
    for (v, k), idx in by_shape.items():
        ms = [casebase.cases[i].metric for i in idx]
        n = len(ms)

        def cols(rows, width: int) -> np.ndarray:
            return np.ascontiguousarray(np.asarray(rows, dtype=np.float32).reshape(n, width, 2)
                                        .transpose(2, 1, 0))

        nan = (float("nan"), float("nan"))
        out[(v, k)] = MetricBlock(
            index=np.asarray(idx, dtype=np.int32),
            ball=cols([m.ball for m in ms], 1)[:, 0],
            ball_inv_tau=1.0 / cols([m.ball_scope for m in ms], 1)[:, 0],
            coordinator=cols([m.coordinator[:2] for m in ms], 1)[:, 0],
            teammates=cols([m.teammates for m in ms], v),
            opponents=cols([m.opponents for m in ms], k),
            opp_inv_tau=1.0 / cols([m.opponent_scopes for m in ms], k),
            target=cols([m.ball_target if m.ball_target is not None else nan for m in ms], 1)[:, 0],
        )
    return out


class MetricRetriever:
    """The Ros et al. retrieval over one case base, packed once at construction."""

    def __init__(self, casebase: CaseBase, cost_threshold_m: float = COST_THRESHOLD_M,
                 clearance_m: float = CLEARANCE_M, top: int = DEFAULT_TOP) -> None:
        check_metric_parameters(cost_threshold_m, clearance_m)
        self.casebase = casebase
        self.cost_threshold_m = float(cost_threshold_m)
        self.clearance_m = float(clearance_m)
        self.top = check_top(top)
        self.blocks = pack_metric(casebase)
        #: The learned worth of the cases (qcbr.preference); None: Ros et al.'s ranking exactly.
        self.prefer: Optional[Preference] = None

    @property
    def nbytes(self) -> int:
        return sum(b.nbytes for b in self.blocks.values())

    def retrieve(self, scene: MetricScene, context: Optional[str] = None) -> MetricRetrieval:
        """The best applicable case for ``scene`` (see the module docstring); ``context`` names the
        scene's kind for a :attr:`prefer` that weighs worth in context, and is otherwise unused."""
        shape = (len(scene.teammates), len(scene.opponents))
        block = self.blocks.get(shape)
        if block is None:
            return metric_fallback(scene)
        f32 = np.float32
        bx, by = f32(scene.ball[0]), f32(scene.ball[1])
        # 1. ball inside the case's ellipse, over every case of the shape
        dx = bx - block.ball[0]
        dy = by - block.ball[1]
        q = np.square(dx * block.ball_inv_tau[0])
        q += np.square(dy * block.ball_inv_tau[1])
        keep = np.flatnonzero(q < 1.0)
        if len(keep) == 0:
            return metric_fallback(scene)
        dx, dy, q = dx[keep], dy[keep], q[keep]
        # 2. every case opponent, moved by d, covered by a scene opponent inside its ellipse
        ok = np.ones(len(keep), dtype=bool)
        for j in range(shape[1]):
            ox = block.opponents[0, j, keep] + dx
            oy = block.opponents[1, j, keep] + dy
            ix, iy = block.opp_inv_tau[0, j, keep], block.opp_inv_tau[1, j, keep]
            covered = np.zeros(len(keep), dtype=bool)
            for px, py in scene.opponents:
                covered |= np.square((f32(px) - ox) * ix) + np.square((f32(py) - oy) * iy) <= 1.0
            ok &= covered
        # 3. adaptation cost: coordinator plus the cheapest assignment of the teammates
        cx, cy = f32(scene.coordinator[0]), f32(scene.coordinator[1])
        cost = np.hypot(cx - (block.coordinator[0, keep] + dx), cy - (block.coordinator[1, keep] + dy))
        walk = [[np.hypot(f32(p[0]) - (block.teammates[0, s, keep] + dx),
                          f32(p[1]) - (block.teammates[1, s, keep] + dy))
                 for p in scene.teammates] for s in range(shape[0])]
        if shape[0]:
            cost += np.min([sum(walk[s][perm[s]] for s in range(shape[0]))
                            for perm in permutations(range(shape[0]))], axis=0)
        ok &= cost <= self.cost_threshold_m
        # 4. the ball's path, moved by d, keeps clear of every scene opponent
        tx = block.target[0, keep] + dx
        ty = block.target[1, keep] + dy
        sx, sy = tx - bx, ty - by
        length2 = sx * sx + sy * sy
        for px, py in scene.opponents:
            wx, wy = f32(px) - bx, f32(py) - by
            t = np.clip((wx * sx + wy * sy) / np.maximum(length2, f32(1e-12)), 0.0, 1.0)
            near = np.hypot(wx - t * sx, wy - t * sy) <= self.clearance_m
            ok &= ~near | np.isnan(tx)
        good = np.flatnonzero(ok)
        if len(good) == 0:
            return metric_fallback(scene)
        prefer = self.prefer
        need = max(self.top, 1, prefer.depth if prefer is not None else 1)
        rank = good[np.lexsort((keep[good], q[good], cost[good]))][:need]
        cases = self.casebase.cases
        k = 0 if prefer is None else prefer.pick([cases[block.index[keep[r]]].id for r in rank], None, context)
        if k:
            rank = np.concatenate((rank[k:k + 1], rank[:k], rank[k + 1:]))
        ranking = tuple(MetricRanked(id=cases[block.index[keep[r]]].id, sim=float(np.exp(-q[r])),
                                     cost_m=float(cost[r])) for r in rank)
        if k is None:  # the reactive play is worth more here than each case weighed
            return msgspec.structs.replace(metric_fallback(scene), ranking=ranking[: self.top])
        best = rank[0]
        mates = _assignment([[float(w[best]) for w in row] for row in walk])
        return MetricRetrieval(case=cases[block.index[keep[best]]], fallback=False,
                               sim=ranking[0].sim, cost_m=ranking[0].cost_m, teammates=mates,
                               ranking=ranking[: self.top])


def _assignment(walk: list[list[float]]) -> tuple[int, ...]:
    """The cheapest assignment: ``walk[s][p]`` is scene teammate p's distance to case slot s."""
    v = len(walk)
    return min(permutations(range(v)), key=lambda perm: sum(walk[s][perm[s]] for s in range(v)))
