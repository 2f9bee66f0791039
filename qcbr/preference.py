"""Which applicable case to play when the case base has learned what its cases are worth
(docs/learning.md §3, "Worth in the ranking").

Algorithm 1 (and the metric method's ranking) orders the applicable cases by similarity and cost
alone: a case that matches exactly is returned at once, however often it has failed. A
:class:`Preference` weighs the first ``depth`` cases of that ranking by their *worth*, the
posterior mean of their success rate under a prior of ``prior`` success weighted as
``prior_weight`` plays::

    worth = (successes + prior_weight * prior) / (uses + prior_weight)

and the retriever plays the worthiest, ties in the ranking's own order. Under a ``margin`` (the
qualitative retriever's), only the ranking's first and the cases within ``margin`` of the least
DistQ among those weighed compete: a case that earned its worth in one scene is not played in
another that it matches only loosely. A case never played is
worth ``prior`` (``default``): a case that keeps failing falls below the untried ones, and a case
that scores rises above them, so the team stops replaying an exact match that loses and keeps
playing a near match that wins. With no preference the retrievers are exactly Algorithm 1 and
Ros et al.'s ranking.

**In context.** A case's worth may depend on the kind of scene: a play proven in midfield can
fail on a wing. A preference with ``in_context`` holds worths per scene context as well (context
-> case id -> worth), and a retrieval that names the query's context reads a case's worth there
first. A case without a worth in that context is worth its overall worth, or, when ``local``,
``default``: what it earned in other scenes does not carry over.

**The reactive play competes.** A preference with a ``reactive`` worth (the reactive fallback's
own record, credited like a case's) weighs the reactive play as one more candidate, after the
ranking's cases: when it is worth more than every case weighed, :meth:`Preference.pick` says so
(None) and the retriever plays the reactive play, so a case worse than the fallback in a kind of
scene stops being played there. Its worth in a context follows the cases' rule
(``reactive_in_context``, else its overall worth, or ``default`` when ``local``); ties go to the
cases.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Optional

from qcbr.errors import QcbrError


@dataclass(frozen=True)
class Preference:
    """``worth`` of the cases that have a record, by case id; ``default`` for the others;
    ``depth`` how many of the ranking's first cases are weighed (at least 1); ``margin``, when
    given, how much more than the least distance a weighed case may have (see the module
    docstring)."""

    worth: Mapping[str, float]
    default: float
    depth: int
    margin: Optional[int] = None
    in_context: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    local: bool = False
    reactive: Optional[float] = None  # None: the reactive play does not compete
    reactive_in_context: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not (isinstance(self.depth, int) and self.depth >= 1):
            raise QcbrError(f"preference depth must be an integer >= 1, got {self.depth!r}")
        if self.margin is not None and not (isinstance(self.margin, int) and self.margin >= 0):
            raise QcbrError(f"preference margin must be an integer >= 0 or None, got {self.margin!r}")

    def pick(self, ids: Sequence[str], dists: Optional[Sequence[int]] = None,
             context: Optional[str] = None) -> Optional[int]:
        """The position, among the first :attr:`depth` of ``ids`` (a ranking, best first), of
        the worthiest case; the first of equals; None when the :attr:`reactive` play is worth
        more than each. ``dists`` are the cases' distances (DistQ), read under a
        :attr:`margin`; ``context`` the query's scene context (see the module docstring).
        ``ids`` must not be empty."""
        here = self.in_context.get(context, {}) if context is not None else None
        overall = {} if here is not None and self.local else self.worth

        def worth(case_id: str) -> float:
            w = None if here is None else here.get(case_id)
            return overall.get(case_id, self.default) if w is None else w

        n = min(self.depth, len(ids))
        near = None if self.margin is None or dists is None else min(dists[:n]) + self.margin
        best, best_worth = 0, worth(ids[0])
        for i in range(1, n):
            if near is not None and dists[i] > near:
                continue
            w = worth(ids[i])
            if w > best_worth:
                best, best_worth = i, w
        if self.reactive is not None and self._reactive_worth(context) > best_worth:
            return None
        return best

    def _reactive_worth(self, context: Optional[str]) -> float:
        w = None if context is None else self.reactive_in_context.get(context)
        if w is not None:
            return w
        return self.default if context is not None and self.local else self.reactive


def posterior_worth(successes: float, uses: int, prior: float, prior_weight: float) -> float:
    """The posterior mean success rate: ``prior`` counted as ``prior_weight`` plays."""
    return (successes + prior_weight * prior) / (uses + prior_weight)
