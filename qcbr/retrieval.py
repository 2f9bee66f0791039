"""Qualitative case retrieval, Algorithm 1 of docs/method.md §2, vectorised over a packed case base.

Use::

    retriever = Retriever(load_casebase("cases.json"), threshold=0.75, matching="best")
    result = retriever.retrieve(problem)        # a Retrieval
    result.case, result.sim, result.assignment  # what to do, how similar, who plays which role

Algorithm 1, exactly: a case with SimQ = 1 is returned at once (the first in case-base order);
cases with SimQ > ``threshold`` are candidates; no candidate gives the reactive case
(``fallback=True``); otherwise the candidates are ranked by CostQ ascending, SimQ descending, then
case-base order, and the first is returned. Only cases of the problem's layout (as many teammates
and opponents, and a goal if the problem has one) are compared; the others are never candidates.

The ranking reported is the best ``top`` cases among the candidates and the exact matches, in
that order. A retriever given a :class:`~qcbr.preference.Preference` (:attr:`Retriever.prefer`,
set by a learning robot) plays the worthiest of the ranking's first ``depth`` cases instead of the
first, and reports it first; without one (the default) retrieval is Algorithm 1 exactly.

A problem is a handful of labels out of 49 each, and a robot meets the same ones again and again
while a scene changes slowly: a retriever made with ``memo=N`` keeps the retrievals of the last N
distinct problems and answers a repeated problem from them (the same Retrieval object: it is
immutable). Only Q-CBR can do this; a metric scene never repeats exactly.

:mod:`qcbr.retrieval_reference` is the same algorithm as a plain loop; the two agree on every
input (tested).

How it is fast (see :mod:`qcbr.packing`): for a query, the teammate groups of the block get their
CostQ in one vectorised step; groups are then visited in increasing CostQ, and only their rows are
scored, by one lookup per unit in a table of distances built for this query. DistQ >= CostQ, so
groups whose CostQ alone exceeds the threshold are never read, and the scan stops as soon as
``top`` candidates are ranked. The visit order depends on the problem's teammates only, so a
retriever keeps it for the last :data:`SCHEDULE_CACHE` teammate-label combinations.

A block of at most :data:`SCAN_MAX_ROWS` rows (a hand-authored case base, like the team's) is
scored by a plain scan instead: per slot, the block keeps the distance of every label to that
slot of every row as Python lists, so a query adds up the rows of its labels. A few dozen numpy
calls cost more than that whole scan there, above all with cold caches, as in a robot's decision
step between everything else it does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property, lru_cache
from itertools import combinations, permutations
from operator import add
from typing import Optional

import msgspec
import numpy as np

from qcbr.cases import Case, CaseBase, Kick, Problem, SearchBall, Solution, Turn, Wait, WalkTo
from qcbr.cnd import CND_MAX_DIST, distance_matrix
from qcbr.eopra import LABEL_INDEX
from qcbr.errors import QcbrError
from qcbr.packing import N_LABELS, ShapeBlock, pack
from qcbr.preference import Preference
from qcbr.similarity import Pairing, check_matching, object_count, score, simq

#: SimQ must exceed this for a case to be a candidate. The paper gives no value; 0.75 means that,
#: on average, each object lies within two CND steps of its place in the case.
DEFAULT_THRESHOLD = 0.75
#: How many ranked candidates a Retrieval reports.
DEFAULT_TOP = 5
REACTIVE_ID = "reactive"
#: A query scores teammate groups in batches of at least this many rows (fewer numpy calls),
#: and blocks of at most ONE_PASS_MAX_ROWS rows in one pass. Both chosen by measurement.
BATCH_MIN_ROWS = 64
ONE_PASS_MAX_ROWS = 1024
#: How many teammate-label combinations a retriever keeps the visit order of.
SCHEDULE_CACHE = 128
#: Blocks of at most this many rows are scored by a Python scan (see the module docstring);
#: chosen by measurement with cold caches.
SCAN_MAX_ROWS = 128


class Ranked(msgspec.Struct, frozen=True):
    """One candidate of the ranking."""

    id: str
    sim: float
    dist: int
    cost: int


class Retrieval(msgspec.Struct, frozen=True):
    """The outcome of one retrieval: the case to reuse and why.

    ``case`` is the retrieved case, or the reactive case when ``fallback`` (then ``sim``, ``dist``,
    ``cost`` and ``assignment`` are None). ``ranking`` lists the best candidates, first = ``case``;
    with ``fallback`` it is empty, or, when the reactive play was worth more than the candidates
    (a :class:`~qcbr.preference.Preference` that lets it compete), the candidates it outweighed.
    """

    case: Case
    fallback: bool
    sim: Optional[float]
    dist: Optional[int]
    cost: Optional[int]
    assignment: Optional[Pairing]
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


def check_memo(memo: int) -> int:
    """``memo`` if it is a non-negative integer; otherwise a QcbrError."""
    if not (isinstance(memo, int) and not isinstance(memo, bool) and memo >= 0):
        raise QcbrError(f"memo must be a non-negative integer, got {memo!r}")
    return memo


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
                 matching: str = "best", top: int = DEFAULT_TOP, memo: int = 0) -> None:
        self.casebase = casebase
        self.threshold = check_threshold(threshold)
        self.matching = check_matching(matching)
        self.top = check_top(top)
        self.memo = check_memo(memo)
        self._memo: dict[Problem | tuple[Problem, str], Retrieval] = {}
        self.blocks = pack(casebase)
        self.prefer = None

    @property
    def prefer(self) -> Optional[Preference]:
        """The learned worth of the cases (see the module docstring); None: Algorithm 1 exactly."""
        return self._prefer

    @prefer.setter
    def prefer(self, prefer: Optional[Preference]) -> None:
        self._prefer = prefer
        self._memo.clear()  # what was retrieved under another worth may not be retrieved now

    @property
    def blocks(self) -> dict[tuple[int, int, bool], ShapeBlock]:
        """The packed case base, one block per layout (:attr:`qcbr.cases.Problem.layout`)."""
        return self._blocks

    @blocks.setter
    def blocks(self, blocks: dict[tuple[int, int, bool], ShapeBlock]) -> None:
        self._blocks = blocks
        self._plans = {layout: _Plan(b, self.threshold, self.matching) for layout, b in blocks.items()}
        self._memo.clear()

    @property
    def nbytes(self) -> int:
        """Bytes of the packed arrays that queries read."""
        return sum(b.nbytes for b in self._blocks.values())

    def retrieve(self, problem: Problem, context: Optional[str] = None) -> Retrieval:
        """Retrieve the case for ``problem`` by Algorithm 1 (see the module docstring); ``context``
        names the scene's kind for a :attr:`prefer` that weighs worth in context, and is
        otherwise unused."""
        if not self.memo:
            return self._retrieve(problem, context)
        key = problem if context is None else (problem, context)
        found = self._memo.get(key)
        if found is None:
            found = self._retrieve(problem, context)
            if len(self._memo) >= self.memo:
                del self._memo[next(iter(self._memo))]  # the problem remembered longest ago
            self._memo[key] = found
        return found

    def _retrieve(self, problem: Problem, context: Optional[str]) -> Retrieval:
        block = self._blocks.get(problem.layout)
        if block is None:
            return fallback(problem)
        plan = self._plans[problem.layout]
        li = LABEL_INDEX
        mates = tuple(li[t] for t in problem.teammates)
        opponents = [li[o] for o in problem.opponents]
        goal = None if problem.goal is None else li[problem.goal]
        prefer = self.prefer
        need = max(self.top, 1, prefer.depth if prefer is not None else 1)
        if block.size <= SCAN_MAX_ROWS:
            ranked = plan.scan(mates, li[problem.ball], opponents, need, goal)
        else:
            batches = plan.schedule(mates)
            tables = plan.tables(li[problem.ball], opponents)
            goal_row = None if goal is None else distance_matrix()[goal]
            ranked = _rank(block, batches, tables, plan.limit, need, goal_row)
        if not ranked:
            return fallback(problem)
        cases = self.casebase.cases
        n = object_count(problem)
        if prefer is not None:
            k = prefer.pick([cases[i].id for _, i, _ in ranked], [d for d, _, _ in ranked], context)
            if k is None:  # the reactive play is worth more here than each case weighed
                return msgspec.structs.replace(fallback(problem), ranking=tuple(
                    Ranked(id=cases[i].id, sim=simq(d, n), dist=d, cost=c) for d, i, c in ranked[: self.top]))
            ranked = [ranked[k], *ranked[:k], *ranked[k + 1:]]
        chosen = cases[ranked[0][1]]
        s = score(problem, chosen.problem, self.matching)
        ranking = tuple(Ranked(id=cases[i].id, sim=simq(d, n), dist=d, cost=c)
                        for d, i, c in ranked[: self.top])
        return Retrieval(case=chosen, fallback=False, sim=s.sim, dist=s.dist, cost=s.cost,
                         assignment=s.assignment, ranking=ranking)


class _Plan:
    """What a block's queries share: the distance limit and the recipes of the per-query tables."""

    def __init__(self, block: ShapeBlock, threshold: float, matching: str) -> None:
        self.block = block
        has_goal = block.goal_codes is not None
        self.limit = distance_limit(threshold, block.teammates + 1 + block.opponents + has_goal)
        v = block.teammates
        self.mate_perms = ([tuple(range(v))] if matching == "fixed" or v == 0
                           else list(permutations(range(v))))
        k = block.opponents
        self.opp_perms = ([tuple(range(k))] if matching == "fixed" or k == 0
                          else list(permutations(range(k))))
        self.fold = matching == "best"
        # A share gives each unit the problem opponents it holds. Under ``best`` matching a unit's
        # table already takes the minimum over the orders of its opponents (see _pair_tables), so
        # only the sharing between units is enumerated; under ``fixed`` there is one share.
        opp_slots = [[s for s in unit if s > 0] for unit in block.units]
        if matching == "fixed":
            self.shares = [[tuple(s - 1 for s in slots) for slots in opp_slots]]
        else:
            self.shares = _shares(list(range(block.opponents)), [len(s) for s in opp_slots])
        self.has_ball = [0 in unit for unit in block.units]
        if block.size <= SCAN_MAX_ROWS:
            self.columns  # built now, not in the first decision  # noqa: B018
        # The visit order depends only on the teammates' labels, which change slowly between the
        # retrievals of a robot: keep the last few.
        self.schedule = lru_cache(maxsize=SCHEDULE_CACHE)(self._schedule)

    def _schedule(self, mates: tuple[int, ...]) -> list["_Batch"]:
        """The batches of rows to score, in increasing CostQ, for problem teammates ``mates``.

        Groups costlier than the limit are left out (DistQ >= CostQ); a batch holds whole CostQ
        levels and at least BATCH_MIN_ROWS rows; a small block is one batch.
        """
        block = self.block
        group_cost = self.group_costs(list(mates))
        start = block.group_start
        if block.size <= ONE_PASS_MAX_ROWS:
            cost = np.repeat(group_cost, start[1:] - start[:-1])
            return [_Batch(slice(0, block.size), cost, None, None,
                           cost.astype(np.int64) << 40 | block.order)]
        by_cost = np.argsort(group_cost, kind="stable")
        by_cost = by_cost[: int(np.searchsorted(group_cost[by_cost], self.limit, side="right"))]
        if len(by_cost) == 0:
            return []
        costs = group_cost[by_cost]
        starts = start[by_cost]
        sizes = start[by_cost + 1] - starts
        level_ends = np.append(np.flatnonzero(costs[1:] != costs[:-1]) + 1, len(costs)).tolist()
        batches = []
        begin = 0
        for end in level_ends:
            rows = int(sizes[begin:end].sum())
            if rows >= BATCH_MIN_ROWS or end == level_ends[-1]:
                if end - begin == 1:
                    first = int(starts[begin])
                    batches.append(_Batch(slice(first, first + rows), costs[begin], None, None,
                                          None))
                else:
                    batches.append(_Batch(None, costs[begin:end], starts[begin:end],
                                          sizes[begin:end], None))
                begin = end
        return batches

    def group_costs(self, mates: list[int]) -> np.ndarray:
        """CostQ of every teammate group (``uint8``)."""
        labels = self.block.group_labels
        if self.block.teammates == 0:
            return np.zeros(len(labels), dtype=np.uint8)
        d = distance_matrix()
        best = None
        for perm in self.mate_perms:
            total = d[mates[perm[0]]][labels[:, 0]]
            for s in range(1, len(perm)):
                total = total + d[mates[perm[s]]][labels[:, s]]
            best = total if best is None else np.minimum(best, total)
        return best

    @cached_property
    def columns(self) -> tuple[list[int], list[list[list[int]]], list[list[int]], list[list[list[int]]],
                               Optional[list[list[int]]]]:
        """The block in case-base order for :meth:`scan`: the case indices, then per teammate
        slot, for the ball, per opponent slot and for the goal (``None`` without one), the
        distance of every label to that slot of every row (``table[label][row]``, Python lists)."""
        block = self.block
        by_case = np.argsort(block.order, kind="stable")
        group = np.repeat(np.arange(len(block.group_labels)), np.diff(block.group_start))[by_case]
        labels = [block.group_labels[group, s] for s in range(block.teammates)]
        rest: list[np.ndarray] = [np.empty(0)] * (1 + block.opponents)
        for unit, codes in zip(block.units, block.unit_codes):
            code = codes[by_case].astype(np.int64)
            for s in reversed(unit):
                rest[s] = code % N_LABELS
                code //= N_LABELS
        d = distance_matrix()

        def table(slot: np.ndarray) -> list[list[int]]:
            return d[:, slot].tolist()

        goal = None if block.goal_codes is None else table(block.goal_codes[by_case])
        return (block.order[by_case].tolist(), [table(x) for x in labels], table(rest[0]),
                [table(x) for x in rest[1:]], goal)

    def scan(self, mates: tuple[int, ...], ball: int, opponents: list[int], need: int,
             goal: Optional[int] = None) -> list[tuple[int, int, int]]:
        """What :func:`_rank` gives, by one pass over :attr:`columns`: the best ``need``
        (dist, case index, cost) within the limit, ranked by CostQ, DistQ, case-base order.
        ``goal`` is the problem goal's label index, given exactly when the block has a goal."""
        index, mate_tables, ball_table, opp_tables, goal_table = self.columns
        cost = _best_sum(self.mate_perms, mates, mate_tables, len(index))
        rest = _best_sum(self.opp_perms, opponents, opp_tables, len(index))
        fixed = ball_table[ball] if goal is None else list(map(add, ball_table[ball], goal_table[goal]))
        limit = self.limit
        found = [(c, dist, i) for c, dist, i in zip(cost, map(add, map(add, cost, rest), fixed), index)
                 if dist <= limit]
        found.sort()
        return [(dist, i, c) for c, dist, i in found[:need]]

    def tables(self, ball: int, opponents: list[int]) -> list[list[np.ndarray]]:
        """Per share, one table per unit: unit code -> summed CND distance of its slots."""
        d = distance_matrix()
        pairs = _pair_tables()[0 if self.fold else 1]
        out = []
        for share in self.shares:
            tables = []
            for has_ball, given in zip(self.has_ball, share):
                parts = [d[ball]] if has_ball else []
                if len(given) == 1:
                    parts.append(d[opponents[given[0]]])
                elif len(given) == 2:
                    parts.append(pairs[opponents[given[0]] * N_LABELS + opponents[given[1]]])
                tables.append(parts[0] if len(parts) == 1
                              else np.add.outer(parts[0], parts[1]).ravel())
            out.append(tables)
        return out


def _best_sum(perms: list[tuple[int, ...]], labels, tables: list[list[list[int]]],
              n: int) -> list[int]:
    """Per row, the least summed distance of ``labels`` to the slots of ``tables`` over the
    matchings ``perms`` (``perm[s]`` is the label that plays slot ``s``)."""
    if not tables:
        return [0] * n
    sums = []
    for perm in perms:
        total = tables[0][labels[perm[0]]]
        for s in range(1, len(tables)):
            total = map(add, total, tables[s][labels[perm[s]]])
        sums.append(total)
    return list(sums[0] if len(sums) == 1 else map(min, *sums))


@lru_cache(maxsize=1)
def _pair_tables() -> tuple[np.ndarray, np.ndarray]:
    """For every pair of problem labels (row ``p1 * 49 + p2``), the table over case pair codes
    ``c1 * 49 + c2`` of the better of both pairings, and of the pairing by index (``uint8``)."""
    d = distance_matrix()
    n = N_LABELS
    by_index = (d[:, None, :, None] + d[None, :, None, :]).reshape(n * n, n * n)
    crossed = (d[:, None, None, :] + d[None, :, :, None]).reshape(n * n, n * n)
    best = np.minimum(by_index, crossed)
    best.setflags(write=False)
    by_index.setflags(write=False)
    return best, by_index


def _shares(objects: list[int], capacities: list[int]) -> list[list[tuple[int, ...]]]:
    """Every way to give each unit a set of ``capacities[u]`` objects (sets in increasing order)."""
    if not capacities:
        return [[]]
    out = []
    for first in combinations(objects, capacities[0]):
        left = [o for o in objects if o not in first]
        out.extend([[first, *more] for more in _shares(left, capacities[1:])])
    return out


@dataclass(frozen=True)
class _Batch:
    """Rows scored together: a contiguous ``rows`` slice with ``cost`` (one CostQ, or one per
    row), or several groups given by ``starts``/``lengths`` with one ``cost`` per group.
    ``base``, when present, is ``cost << 40 | case index`` per row, ready for the ranking keys."""

    rows: Optional[slice]
    cost: object
    starts: Optional[np.ndarray]
    lengths: Optional[np.ndarray]
    base: Optional[np.ndarray]

    def materialise(self) -> tuple[object, object]:
        """``(rows, cost)`` ready to index the block's arrays."""
        if self.rows is not None:
            return self.rows, self.cost
        offsets = np.repeat(self.starts - (np.cumsum(self.lengths) - self.lengths), self.lengths)
        offsets += np.arange(len(offsets))
        return offsets, np.repeat(self.cost, self.lengths)


def _rank(block: ShapeBlock, batches: list[_Batch], tables, limit: int, need: int,
          goal_row: Optional[np.ndarray] = None) -> list[tuple[int, int, int]]:
    """The best ``need`` (dist, case index, cost), scoring the batches in order until found.
    ``goal_row`` is the CND row of the problem's goal, given exactly when the block has a goal."""
    ranked: list[tuple[int, int, int]] = []
    for batch in batches:
        rows, cost = batch.materialise()
        dist = _rest_distance(block, tables, rows)
        dist += cost
        if goal_row is not None:
            dist += goal_row.take(block.goal_codes[rows])
        ok = (dist <= limit).nonzero()[0]
        if len(ok) == 0:
            continue
        want = need - len(ranked)
        if batch.base is None and isinstance(rows, slice):
            # One group: its rows are in case-base order and share one CostQ, so a stable sort
            # by DistQ is the ranking.
            d = dist[ok]
            pick = d.argsort(kind="stable")[:want]
            cases = block.order[rows][ok[pick]].tolist()
            ranked.extend(zip(d[pick].tolist(), cases, [int(cost)] * len(cases)))
        else:
            if batch.base is not None:
                keys = batch.base[ok] | dist[ok].astype(np.int64) << 32
            else:
                keys = (cost[ok].astype(np.int64) << 40 | dist[ok].astype(np.int64) << 32
                        | block.order[rows[ok]])
            ranked.extend((int(k >> 32) & 0xFF, int(k & 0xFFFFFFFF), int(k >> 40))
                          for k in _smallest(keys, want))
        if len(ranked) >= need:
            break
    return ranked


def _smallest(keys: np.ndarray, k: int) -> list[int]:
    """The ``k`` smallest of ``keys`` (which it reorders), in increasing order."""
    if len(keys) > k:
        keys.partition(k - 1)
        keys = keys[:k]
    keys.sort()
    return keys.tolist()


def _rest_distance(block: ShapeBlock, splits: list[list[np.ndarray]], rows) -> np.ndarray:
    """The ball's and opponents' distance of the given rows: minimum over the opponent shares."""
    codes = [c[rows] for c in block.unit_codes]
    best = None
    for tables in splits:
        total = tables[0].take(codes[0])
        for u in range(1, len(codes)):
            total += tables[u].take(codes[u])
        best = total if best is None else np.minimum(best, total, out=best)
    return best
