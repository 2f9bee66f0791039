"""Retain and maintain (docs/learning.md §2-§4): a case base that learns which of its cases work.

A :class:`LearnedCaseBase` is a :class:`~qcbr.cases.CaseBase` with a :class:`~qcbr.credit.CaseRecord`
per case id (a case without one is authored and uncredited) and a learning ``step``, the number of
plays credited so far. Every function returns a new base and leaves its argument alone:

- :func:`credit` counts how an adopted case's play ended (step + 1), and, in a base that keeps
  one (:func:`keeping_reactive`), how a play of the reactive fallback ended;
- :func:`retain` adds a successful play's case, or merges it into a near-duplicate;
- :func:`maintain` forgets the cases that keep failing and keeps the base within its bound;
- :func:`usable` is the case base retrieval is given: the most useful cases first;
- :func:`preference` is what retrieval weighs the applicable cases by (``rank_by_worth``).

With no credit anywhere (learning off, or a fresh :func:`learned` base) :func:`usable` returns the
very ``CaseBase`` it was given, so retrieval is exactly what it is without learning.
"""

from __future__ import annotations

from itertools import permutations
from typing import Annotated, Literal, Optional

import msgspec

from qcbr.cases import Case, CaseBase, MetricPart, reordered
from qcbr.cnd import distance_matrix
from qcbr.credit import SHOT_WEIGHT, CaseRecord, Outcome, credited, credited_in, failing, utility, wilson
from qcbr.eopra import LABEL_INDEX
from qcbr.errors import QcbrError
from qcbr.preference import Preference, posterior_worth
from qcbr.retrieval import REACTIVE_ID
from qcbr.similarity import score

Fraction = Annotated[float, msgspec.Meta(ge=0.0, le=1.0)]
AUTHORED = CaseRecord()


class LearningPolicy(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """How the case base learns (read from users: bounded).

    - ``min_uses``, ``forget_below``: a case is forgotten once it has at least ``min_uses`` uses
      and the Wilson upper bound of its success rate is below ``forget_below``.
    - ``max_cases``: the bound on the case base; :func:`maintain` drops the least useful beyond it.
    - ``merge_sim``: a retained case whose problem has SimQ >= ``merge_sim`` with a case of the same
      shape and the same solution merges into it (1.0: only an identical qualitative scene).
    - ``utility_order``: retrieval sees the cases in decreasing utility (see :func:`usable`).
    - ``optimistic_ties``: with ``utility_order``, cases of equal utility come in decreasing
      Wilson upper bound, so a case not yet tried goes before one that has only failed (off:
      ties in case-base order only).
    - ``rank_by_worth``: retrieval plays the worthiest of the first ``rank_depth`` applicable
      cases of its ranking (:mod:`qcbr.preference`; off: the ranking's first, as always). With
      ``worth = "mean"`` a case is worth the posterior mean success rate, ``prior`` counted as
      ``prior_weight`` plays, so an untried case goes before one that has failed (exploring);
      with ``"lower"`` its utility (the Wilson lower bound), so an untried case is worth 0 and
      only a case that has scored goes before the ranking's first (exploiting). ``rank_margin``:
      the qualitative retriever weighs only cases within this many CND steps (DistQ) of the
      least distance among those weighed, besides its ranking's first (-1: no margin).
    - ``context``: with ``"scene"``, a play's outcome is credited in the context of the scene it
      was decided in as well as in all, and a retrieval weighs a case's worth in the query's
      context (:mod:`qcbr.preference`, "In context"); ``"none"``: one worth per case.
      ``context_prior``: what a case's worth in a context starts from, before its plays there:
      ``"case"``, its overall worth (a case proven elsewhere is tried first, and has to fail here
      to give way); ``"flat"``, ``prior`` (what it earned elsewhere does not carry over).
    - ``reactive_competes``: with ``rank_by_worth``, the reactive fallback keeps a record of its
      own plays (:attr:`LearnedCaseBase.reactive`), credited like a case's, and retrieval plays
      it instead of the applicable cases wherever it is worth more than each of those weighed,
      by the same worth and in context by the same rule (:mod:`qcbr.preference`, "The reactive
      play competes"); off: the reactive play is played only where no case applies.
    - ``shot_weight``: what a shot on target that did not score counts for in every worth,
      utility and forgetting test, as a fraction of a goal (:mod:`qcbr.credit`; 0: goals only).
    """

    min_uses: Annotated[int, msgspec.Meta(ge=1, le=1_000_000)] = 3
    forget_below: Fraction = 0.15
    max_cases: Annotated[int, msgspec.Meta(ge=1, le=10_000_000)] = 10000
    merge_sim: Fraction = 1.0
    utility_order: bool = True
    optimistic_ties: bool = False
    rank_by_worth: bool = False
    rank_depth: Annotated[int, msgspec.Meta(ge=1, le=1000)] = 8
    prior: Fraction = 0.25
    prior_weight: Annotated[float, msgspec.Meta(gt=0.0, le=1000.0)] = 2.0
    worth: Literal["mean", "lower"] = "mean"
    rank_margin: Annotated[int, msgspec.Meta(ge=-1, le=1000)] = -1
    context: Literal["none", "scene"] = "none"
    context_prior: Literal["case", "flat"] = "case"
    shot_weight: Fraction = SHOT_WEIGHT
    reactive_competes: bool = False

    def __post_init__(self) -> None:
        # Meta bounds hold for decoded policies; this holds them for constructed ones too.
        for name, low, high in (("min_uses", 1, 1_000_000), ("forget_below", 0.0, 1.0),
                                ("max_cases", 1, 10_000_000), ("merge_sim", 0.0, 1.0),
                                ("rank_depth", 1, 1000), ("rank_margin", -1, 1000), ("prior", 0.0, 1.0),
                                ("prior_weight", 1e-9, 1000.0), ("shot_weight", 0.0, 1.0)):
            value = getattr(self, name)
            if not low <= value <= high:
                raise QcbrError(f"learning policy {name} must be in [{low}, {high}], got {value!r}")
        if self.reactive_competes and not self.rank_by_worth:
            raise QcbrError("learning policy reactive_competes needs rank_by_worth: the reactive play "
                            "competes in the ranking by worth")


class LearnedCaseBase(msgspec.Struct, frozen=True):
    """Cases, their records by case id, and the learning step (plays credited so far).

    ``forgotten`` and ``evicted`` count the cases :func:`maintain` has deleted over the base's
    history: forgotten because they kept failing, evicted to keep the bound. ``reactive`` is the
    record of the reactive fallback's plays, kept only by a base that lets the reactive play
    compete (:func:`keeping_reactive`; None: its plays are not counted).
    """

    cases: CaseBase
    records: dict[str, CaseRecord]
    step: int = 0
    forgotten: int = 0
    evicted: int = 0
    reactive: Optional[CaseRecord] = None

    def __post_init__(self) -> None:
        for name in ("step", "forgotten", "evicted"):
            if getattr(self, name) < 0:
                raise QcbrError(f"{name} must be a non-negative integer, got {getattr(self, name)}")
        ids = {c.id for c in self.cases.cases}
        for case_id, rec in self.records.items():
            if case_id not in ids:
                raise QcbrError(f"records[{case_id!r}]: no case has this id")
            if rec.created > self.step:
                raise QcbrError(f"records[{case_id!r}].created: {rec.created} is after step {self.step}")
            _check_contexts(f"records[{case_id!r}]", rec)
        if self.reactive is not None:
            if self.reactive.origin != "authored" or self.reactive.created:
                raise QcbrError("reactive: the reactive play's record has no origin or step of its own")
            _check_contexts("reactive", self.reactive)

    def record(self, case_id: str) -> CaseRecord:
        """The record of ``case_id`` (authored and uncredited when it has none)."""
        return self.records.get(case_id, AUTHORED)

    def age(self, case_id: str) -> int:
        """Learning steps since the case entered the base."""
        return self.step - self.record(case_id).created


def learned(base: CaseBase) -> LearnedCaseBase:
    """``base`` with every case authored and uncredited, at step 0."""
    return LearnedCaseBase(cases=base, records={}, step=0)


def keeping_reactive(base: LearnedCaseBase) -> LearnedCaseBase:
    """``base`` keeping a record of the reactive fallback's plays (uncredited if it had none)."""
    return base if base.reactive is not None else msgspec.structs.replace(base, reactive=AUTHORED)


def _check_contexts(where: str, rec: CaseRecord) -> None:
    named = [c.context for c in rec.contexts]
    if len(set(named)) != len(named):
        twice = next(k for k in named if named.count(k) > 1)
        raise QcbrError(f"{where}.contexts: context {twice!r} is given twice")


def credit(base: LearnedCaseBase, case_id: str, outcome: Outcome,
           context: Optional[str] = None) -> LearnedCaseBase:
    """Count one play of ``case_id`` that ended in ``outcome``, in all and, when given, in the
    scene ``context`` it was decided in; the step advances by one.

    The reactive fallback ``"reactive"`` is credited in :attr:`LearnedCaseBase.reactive` when the
    base keeps it. An id the base does not hold (the reactive fallback otherwise, or a case
    forgotten since it was adopted) leaves the base unchanged.
    """
    if case_id == REACTIVE_ID and base.reactive is not None:
        return msgspec.structs.replace(base, reactive=credited_in(base.reactive, outcome, context),
                                       step=base.step + 1)
    if case_id == REACTIVE_ID or case_id not in _index(base.cases):
        credited(AUTHORED.credit, outcome)  # an unknown outcome is still an error
        return base
    records = dict(base.records)
    records[case_id] = credited_in(base.record(case_id), outcome, context)
    return msgspec.structs.replace(base, records=records, step=base.step + 1)


def retain(base: LearnedCaseBase, case: Case, policy: LearningPolicy) -> tuple[LearnedCaseBase, str]:
    """Keep a successful play's ``case``; returns the new base and the id the play is kept under.

    If a case of the same shape has a problem with SimQ >= ``policy.merge_sim`` against the
    play's and the same solution (up to which teammate plays which slot, as the SimQ assignment
    pairs them), the play merges into it: the most similar such case, ties in case-base order.
    A merge adds no case; an authored case becomes ``merged`` (a retained one stays
    ``retained``), and a case without a metric part takes the play's, so the metric method can
    use it. Otherwise the case is appended with origin ``retained``, created at the current step,
    under its own id, or ``ID@STEP`` (then ``ID@STEP.2``, ...) when that id is taken or is the
    reactive fallback's. No credit is given here: credit the returned id with the play's outcome.
    The base may then exceed ``policy.max_cases`` until :func:`maintain`.
    """
    target = _merge_target(base.cases, case, policy.merge_sim)
    if target is not None:
        old, mates = target
        rec = base.record(old.id)
        origin = "merged" if rec.origin == "authored" else rec.origin
        records = {**base.records, old.id: msgspec.structs.replace(rec, origin=origin)}
        cases = base.cases
        if old.metric is None and case.metric is not None:
            fuller = msgspec.structs.replace(old, metric=_reordered_metric(case.metric, mates))
            cases = CaseBase(cases=tuple(fuller if c is old else c for c in cases.cases))
        return msgspec.structs.replace(base, cases=cases, records=records), old.id
    new_id = _fresh_id(base, case.id)
    kept = msgspec.structs.replace(case, id=new_id) if new_id != case.id else case
    records = {**base.records, new_id: CaseRecord(origin="retained", created=base.step)}
    cases = CaseBase(cases=base.cases.cases + (kept,))
    return msgspec.structs.replace(base, cases=cases, records=records), new_id


def maintain(base: LearnedCaseBase, policy: LearningPolicy) -> LearnedCaseBase:
    """Forget the cases that keep failing (:func:`~qcbr.credit.failing`), then keep at most
    ``policy.max_cases``: the lowest utility goes first, ties the oldest first (it has had the
    longest to prove itself), then the last in case-base order. The kept cases keep their order
    and records; the step is unchanged, and ``forgotten`` and ``evicted`` count what went.
    Nothing to drop: the same base is returned."""
    cases = base.cases.cases
    # Only a case with a record can have failed: in a base of thousands the rest are not tested.
    gone = {k for k, r in base.records.items()
            if failing(r.credit, policy.min_uses, policy.forget_below, policy.shot_weight)}
    if not gone and len(cases) <= policy.max_cases:
        return base
    keep = [i for i, c in enumerate(cases) if c.id not in gone]
    forgotten = len(cases) - len(keep)
    excess = len(keep) - policy.max_cases
    if excess > 0:
        order = sorted(keep, key=lambda i: (utility(base.record(cases[i].id).credit, policy.shot_weight),
                                            -base.age(cases[i].id), -i))
        dropped = set(order[:excess])
        keep = [i for i in keep if i not in dropped]
    if len(keep) == len(cases):
        return base
    kept = tuple(cases[i] for i in keep)
    ids = {c.id for c in kept}
    records = {k: r for k, r in base.records.items() if k in ids}
    return msgspec.structs.replace(base, cases=CaseBase(cases=kept), records=records,
                                   forgotten=base.forgotten + forgotten,
                                   evicted=base.evicted + max(excess, 0))


def usable(base: LearnedCaseBase, policy: LearningPolicy) -> CaseBase:
    """The case base retrieval is given.

    With ``policy.utility_order`` the cases come in decreasing utility, ties in case-base order
    (a stable sort; with ``policy.optimistic_ties`` equal utilities by decreasing Wilson upper
    bound first), so Algorithm 1's first exact match and its final case-order tie-break go to the
    most useful case; the ranking by CostQ and SimQ (or the metric cost and similarity) is
    untouched. When that order is the case-base order (above all: no case credited) or without
    ``utility_order``, ``base.cases`` itself is returned, so retrieval is exactly today's.
    """
    cases = base.cases.cases
    if not policy.utility_order or not base.records:
        return base.cases
    # Only credited cases can differ from the uncredited ones' key: in a base of thousands the
    # rest are not scored one by one.
    worth = [_worth(AUTHORED.credit, policy)] * len(cases)
    index = _index(base.cases)
    for case_id, rec in base.records.items():
        worth[index[case_id]] = _worth(rec.credit, policy)
    if all(a >= b for a, b in zip(worth, worth[1:])):
        return base.cases
    order = sorted(range(len(cases)), key=worth.__getitem__, reverse=True)
    return CaseBase(cases=tuple(cases[i] for i in order))


def preference(base: LearnedCaseBase, policy: LearningPolicy) -> Optional[Preference]:
    """What retrieval weighs the applicable cases by, or None (``rank_by_worth`` off): every
    credited case's worth (``policy.worth``), that of a case never played for the others, with
    ``policy.context = "scene"`` the worth of each case in each context it was played in, and
    with ``policy.reactive_competes`` the reactive play's worth, from the base's record of it."""
    if not policy.rank_by_worth:
        return None
    lower = policy.worth == "lower"
    untried = 0.0 if lower else policy.prior

    def value(c, prior: float) -> float:
        if lower:
            return utility(c, policy.shot_weight)
        return posterior_worth(c.successes_at(policy.shot_weight), c.uses, prior, policy.prior_weight)

    worth = {case_id: value(r.credit, policy.prior) for case_id, r in base.records.items() if r.credit.uses}
    in_context: dict[str, dict[str, float]] = {}
    flat = policy.context_prior == "flat"
    scene = policy.context == "scene"
    if scene:
        for case_id, r in base.records.items():
            start = policy.prior if flat else worth.get(case_id, untried)
            for held in r.contexts:
                in_context.setdefault(held.context, {})[case_id] = value(held.credit, start)
    reactive, reactive_in_context = None, {}
    if policy.reactive_competes:
        r = base.reactive or AUTHORED
        reactive = value(r.credit, policy.prior) if r.credit.uses else untried
        start = policy.prior if flat else reactive
        reactive_in_context = {held.context: value(held.credit, start) for held in r.contexts} if scene else {}
    return Preference(worth=worth, default=untried, depth=policy.rank_depth,
                      margin=None if policy.rank_margin < 0 else policy.rank_margin,
                      in_context=in_context, local=scene and flat,
                      reactive=reactive, reactive_in_context=reactive_in_context)


def _worth(c, policy: LearningPolicy) -> tuple[float, float]:
    """The sort key of :func:`usable`: utility, then (optimistic ties) the Wilson upper bound."""
    low, high = wilson(c.successes_at(policy.shot_weight), c.uses)
    return low, (high if policy.optimistic_ties else 0.0)


def _index(cb: CaseBase) -> dict[str, int]:
    return {c.id: i for i, c in enumerate(cb.cases)}


def _fresh_id(base: LearnedCaseBase, wanted: str) -> str:
    taken = _index(base.cases)
    if wanted not in taken and wanted != REACTIVE_ID:
        return wanted
    candidate, n = f"{wanted}@{base.step}", 1
    while candidate in taken:
        n += 1
        candidate = f"{wanted}@{base.step}.{n}"
    return candidate


def _merge_target(cb: CaseBase, case: Case, merge_sim: float) -> Optional[tuple[Case, tuple[int, ...]]]:
    """The case ``case`` merges into and how the play's teammates map onto its slots, or None."""
    best: Optional[tuple[float, Case, tuple[int, ...]]] = None
    shape, plan_length = case.problem.shape, len(case.solution.coordinator)
    # SimQ = 1 exactly when the labels agree as multisets: a cheap test that skips scoring
    key = _labels(case) if merge_sim >= 1.0 else None
    for old in cb.cases:
        if old.problem.shape != shape or len(old.solution.coordinator) != plan_length:
            continue
        if key is not None and _labels(old) != key:
            continue
        s = score(case.problem, old.problem)
        if s.sim < merge_sim or (best is not None and s.sim <= best[0]):
            continue
        mates = _same_plan(case, old, s.cost)
        if mates is not None:
            best = (s.sim, old, mates)
    return None if best is None else (best[1], best[2])


def _labels(case: Case) -> tuple:
    p = case.problem
    return p.ball, sorted(p.teammates), sorted(p.opponents)


def _same_plan(case: Case, old: Case, cost: int) -> Optional[tuple[int, ...]]:
    """An assignment of the play's teammates to ``old``'s slots as cheap as SimQ's (``cost``)
    under which the two solutions are the same, or None. ``mates[s]`` plays slot ``s``."""
    d = distance_matrix()
    mine = [LABEL_INDEX[t] for t in case.problem.teammates]
    theirs = [LABEL_INDEX[t] for t in old.problem.teammates]
    for mates in permutations(range(len(mine))):
        if sum(int(d[mine[p], theirs[s]]) for s, p in enumerate(mates)) != cost:
            continue
        if reordered(case.solution, mates) == old.solution:
            return mates
    return None


def _reordered_metric(metric: MetricPart, mates: tuple[int, ...]) -> MetricPart:
    """The metric part with teammate ``mates[s]`` (and its target) moved to slot ``s``."""
    targets = tuple(metric.targets[p] for p in mates) if metric.targets else ()
    return msgspec.structs.replace(metric, teammates=tuple(metric.teammates[p] for p in mates),
                                   targets=targets)
