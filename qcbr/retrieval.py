"""Qualitative case retrieval, Algorithm 1 of PAPER.md §2, vectorised over a packed case base.

Use::

    retriever = Retriever(CaseBase.load("cases.json"), threshold=0.75, matching="best")
    result = retriever.retrieve(problem)        # a Retrieval
    result.case, result.sim, result.assignment  # what to do, how similar, who plays which role

Algorithm 1, exactly: a case with SimQ = 1 is returned at once (the first in case-base order);
cases with SimQ > ``threshold`` are candidates; no candidate gives the reactive case
(``fallback=True``); otherwise the candidates are ranked by CostQ ascending, SimQ descending, then
case-base order, and the first is returned. Only cases of the problem's shape (as many teammates
and opponents) are compared; the others are never candidates.

The ranking reported is the best ``top`` cases among the candidates and the exact matches, in
that order. :mod:`qcbr.retrieval_reference` is the same algorithm as a plain loop; the two agree
on every input (tested).

How it is fast (see :mod:`qcbr.packing`): for a query, the teammate groups of the block get their
CostQ in one vectorised step; groups are then visited in increasing CostQ, and only their rows are
scored, by one lookup per unit in a table of distances built for this query. DistQ >= CostQ, so
groups whose CostQ alone exceeds the threshold are never read, and the scan stops as soon as
``top`` candidates are ranked.
"""

from __future__ import annotations

import math
from itertools import combinations, permutations
from typing import Optional

import msgspec
import numpy as np

from qcbr.cases import Case, CaseBase, Kick, Problem, SearchBall, Solution, Turn, Wait, WalkTo
from qcbr.cnd import CND_MAX_DIST, distance_matrix
from qcbr.eopra import LABEL_INDEX
from qcbr.errors import QcbrError
from qcbr.packing import ShapeBlock, pack
from qcbr.similarity import Assignment, check_matching, object_count, score, simq

#: SimQ must exceed this for a case to be a candidate. The paper gives no value; 0.75 means that,
#: on average, each object lies within two CND steps of its place in the case.
DEFAULT_THRESHOLD = 0.75
#: How many ranked candidates a Retrieval reports.
DEFAULT_TOP = 5
REACTIVE_ID = "reactive"


class Ranked(msgspec.Struct, frozen=True):
    """One candidate of the ranking."""

    id: str
    sim: float
    dist: int
    cost: int


class Retrieval(msgspec.Struct, frozen=True):
    """The outcome of one retrieval: the case to reuse and why.

    ``case`` is the retrieved case, or the reactive case when ``fallback`` (then ``sim``, ``dist``,
    ``cost`` and ``assignment`` are None). ``ranking`` lists the best candidates, first = ``case``.
    """

    case: Case
    fallback: bool
    sim: Optional[float]
    dist: Optional[int]
    cost: Optional[int]
    assignment: Optional[Assignment]
    ranking: tuple[Ranked, ...]

    @property
    def case_id(self) -> str:
        return self.case.id

    def to_builtins(self) -> dict:
        """The CLI's JSON form: ``{"case": ID or "reactive", "fallback", "sim", ...}``."""
        return {
            "case": self.case.id,
            "fallback": self.fallback,
            "sim": self.sim,
            "dist": self.dist,
            "cost": self.cost,
            "assignment": msgspec.to_builtins(self.assignment),
            "ranking": msgspec.to_builtins(self.ranking),
            "solution": msgspec.to_builtins(self.case.solution),
        }


def reactive_case(problem: Problem) -> Case:
    """The pre-defined reactive case: search the ball, walk to it, face the goal, kick; teammates
    wait."""
    solution = Solution(
        coordinator=(SearchBall(), WalkTo(target="ball"), Turn(target="goal"), Kick(target="goal")),
        teammates=tuple((Wait(),) for _ in problem.teammates),
    )
    return Case(id=REACTIVE_ID, problem=problem, solution=solution)


def fallback(problem: Problem) -> Retrieval:
    """The Retrieval that returns the reactive case."""
    return Retrieval(case=reactive_case(problem), fallback=True, sim=None, dist=None, cost=None,
                     assignment=None, ranking=())


def check_threshold(threshold: float) -> float:
    """``threshold`` if it is a number in [0, 1]; otherwise a QcbrError."""
    if not (isinstance(threshold, (int, float)) and math.isfinite(threshold) and 0 <= threshold <= 1):
        raise QcbrError(f"threshold must be a number in [0, 1], got {threshold!r}")
    return float(threshold)


def check_top(top: int) -> int:
    """``top`` if it is a non-negative integer; otherwise a QcbrError."""
    if not (isinstance(top, int) and top >= 0):
        raise QcbrError(f"top must be a non-negative integer, got {top!r}")
    return top


def distance_limit(threshold: float, n_objects: int) -> int:
    """The largest DistQ a case may have and still be returned: SimQ > threshold, or SimQ = 1."""
    ok = [d for d in range(CND_MAX_DIST * n_objects + 1) if simq(d, n_objects) > threshold]
    return max(ok, default=0)


class Retriever:
    """Algorithm 1 over one case base, packed once at construction."""

    def __init__(self, casebase: CaseBase, threshold: float = DEFAULT_THRESHOLD,
                 matching: str = "best", top: int = DEFAULT_TOP) -> None:
        self.casebase = casebase
        self.threshold = check_threshold(threshold)
        self.matching = check_matching(matching)
        self.top = check_top(top)
        self.blocks = pack(casebase)

    @property
    def nbytes(self) -> int:
        """Bytes of the packed arrays that queries read."""
        return sum(b.nbytes for b in self.blocks.values())

    def retrieve(self, problem: Problem) -> Retrieval:
        """Retrieve the case for ``problem`` by Algorithm 1 (see the module docstring)."""
        block = self.blocks.get(problem.shape)
        if block is None:
            return fallback(problem)
        n = object_count(problem)
        limit = distance_limit(self.threshold, n)
        mates = [LABEL_INDEX[t] for t in problem.teammates]
        rest = [LABEL_INDEX[problem.ball], *(LABEL_INDEX[o] for o in problem.opponents)]
        group_cost = self._group_costs(block, mates)
        splits = self._split_tables(block, rest)
        need = max(self.top, 1)
        ranked: list[tuple[int, int, int]] = []  # (dist, case index, cost), best first
        for cost in np.unique(group_cost[group_cost <= limit]).tolist():
            rows = _rows(block.group_start, np.flatnonzero(group_cost == cost))
            dist = _rest_distance(block, splits, rows) + np.uint8(cost)
            ok = np.flatnonzero(dist <= limit)
            if len(ok) == 0:
                continue
            keys = (dist[ok].astype(np.int64) << 32) | block.order[rows][ok]
            want = need - len(ranked)
            if len(keys) > want:
                keys = np.partition(keys, want - 1)[:want]
            keys.sort()
            ranked.extend((int(k >> 32), int(k & 0xFFFFFFFF), cost) for k in keys.tolist())
            if len(ranked) >= need:
                break
        if not ranked:
            return fallback(problem)
        cases = self.casebase.cases
        chosen = cases[ranked[0][1]]
        s = score(problem, chosen.problem, self.matching)
        ranking = tuple(Ranked(id=cases[i].id, sim=simq(d, n), dist=d, cost=c)
                        for d, i, c in ranked[: self.top])
        return Retrieval(case=chosen, fallback=False, sim=s.sim, dist=s.dist, cost=s.cost,
                         assignment=s.assignment, ranking=ranking)

    def _group_costs(self, block: ShapeBlock, mates: list[int]) -> np.ndarray:
        """CostQ of every teammate group (``uint8``), under this retriever's matching."""
        d = distance_matrix()
        v = block.teammates
        if v == 0:
            return np.zeros(len(block.group_labels), dtype=np.uint8)
        perms = [tuple(range(v))] if self.matching == "fixed" else permutations(range(v))
        best = None
        for perm in perms:
            total = d[mates[perm[0]]][block.group_labels[:, 0]]
            for s in range(1, v):
                total = total + d[mates[perm[s]]][block.group_labels[:, s]]
            best = total if best is None else np.minimum(best, total)
        return best

    def _split_tables(self, block: ShapeBlock, rest: list[int]) -> list[list[np.ndarray]]:
        """For each way of sharing the problem's opponents among the units, one table per unit.

        A table maps a unit code to the summed CND distance of its slots. Under ``best`` matching
        a table already takes the minimum over the orders of the opponents given to its unit, so
        only the sharing between units is enumerated; under ``fixed`` there is one way.
        """
        d = distance_matrix()
        opp_slots = [[s for s in unit if s > 0] for unit in block.units]
        if self.matching == "fixed":
            shares = [[tuple(s - 1 for s in slots) for slots in opp_slots]]
        else:
            shares = _shares(list(range(block.opponents)), [len(s) for s in opp_slots])
        out = []
        for share in shares:
            tables = []
            for unit, given in zip(block.units, share):
                orders = [given] if self.matching == "fixed" else list(permutations(given))
                table = None
                for order in orders:
                    objects = iter(order)
                    rows = [d[rest[0]] if s == 0 else d[rest[1 + next(objects)]] for s in unit]
                    t = rows[0]
                    for row in rows[1:]:
                        t = np.add.outer(t, row)
                    t = t.ravel()
                    table = t if table is None else np.minimum(table, t)
                tables.append(table)
            out.append(tables)
        return out


def _shares(objects: list[int], capacities: list[int]) -> list[list[tuple[int, ...]]]:
    """Every way to give each unit a set of ``capacities[u]`` objects (sets in increasing order)."""
    if not capacities:
        return [[]]
    out = []
    for first in combinations(objects, capacities[0]):
        left = [o for o in objects if o not in first]
        out.extend([[first, *more] for more in _shares(left, capacities[1:])])
    return out


def _rows(group_start: np.ndarray, groups: np.ndarray) -> np.ndarray | slice:
    """The packed rows of the given groups, as a slice when they are one group."""
    if len(groups) == 1:
        g = int(groups[0])
        return slice(int(group_start[g]), int(group_start[g + 1]))
    starts = group_start[groups]
    lengths = group_start[groups + 1] - starts
    offsets = np.repeat(starts - (np.cumsum(lengths) - lengths), lengths)
    return offsets + np.arange(int(lengths.sum()))


def _rest_distance(block: ShapeBlock, splits: list[list[np.ndarray]], rows) -> np.ndarray:
    """The ball's and opponents' distance of the given rows: minimum over the opponent shares."""
    codes = [c[rows] for c in block.unit_codes]
    best = None
    for tables in splits:
        total = np.take(tables[0], codes[0])
        for table, code in zip(tables[1:], codes[1:]):
            total += np.take(table, code)
        best = total if best is None else np.minimum(best, total, out=best)
    return best
