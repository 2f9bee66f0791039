"""Revise (docs/learning.md §1): what happened when an adopted case's play ended, and what it is worth.

Each case has a :class:`Credit`: one count per :data:`Outcome`. Its worth is one number with its
uncertainty, the same rule for the qualitative and the metric method:

- a *success* is a goal; a shot on target that did not score counts as :data:`SHOT_WEIGHT` of a
  success (half, unless a learning policy says otherwise); a lost ball, a ball out, a blocked
  play and a time-out count as none;
- :func:`utility` is the Wilson lower bound (z = :data:`Z`) of the success rate, so a case must be
  used several times before it can rank high, and 0.0 for a case never used;
- :func:`failing` says a case keeps failing: after at least ``min_uses`` uses, even the Wilson
  *upper* bound of its success rate is below a level, i.e. it is unlikely to be any better.

A :class:`CaseRecord` is what the case base keeps about a case beyond the case: where it came from
(authored, retained from play, or authored and merged with a retained play), the learning step at
which it entered, and its credit, in all and, when the plays were credited in context, per scene
context (:data:`ContextKey`, docs/learning.md §3): a case may work in one kind of scene and fail
in another.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, get_args

import msgspec

from qcbr.errors import QcbrError

Outcome = Literal["goal", "shot", "lost", "out", "blocked", "timeout"]
OUTCOMES: tuple[str, ...] = get_args(Outcome)
Origin = Literal["authored", "retained", "merged"]
ORIGINS: tuple[str, ...] = get_args(Origin)

#: The normal quantile of the Wilson interval: 1.96 is a two-sided 95 % interval.
Z = 1.96
#: What a shot on target that did not score adds to the success count, unless a policy says.
SHOT_WEIGHT = 0.5

Count = Annotated[int, msgspec.Meta(ge=0)]
#: A scene context: a short string naming the kind of scene a play was decided in (how it is made is
#: the caller's: processes/strategies/scene_context.py in play). Bounded, as it is read from files
#: and teammates.
ContextKey = Annotated[str, msgspec.Meta(min_length=1, max_length=160)]
#: How many contexts a record keeps the credit of; beyond it the least played goes (its plays stay
#: in the record's overall credit).
MAX_CONTEXTS = 64


class Credit(msgspec.Struct, frozen=True, omit_defaults=True, forbid_unknown_fields=True):
    """How the plays of one adopted case ended: one count per outcome."""

    goal: Count = 0
    shot: Count = 0
    lost: Count = 0
    out: Count = 0
    blocked: Count = 0
    timeout: Count = 0

    @property
    def uses(self) -> int:
        """How many plays of the case ended (every outcome counts)."""
        return self.goal + self.shot + self.lost + self.out + self.blocked + self.timeout

    @property
    def successes(self) -> float:
        """Goals plus :data:`SHOT_WEIGHT` of each shot on target that did not score."""
        return self.successes_at(SHOT_WEIGHT)

    def successes_at(self, shot_weight: float) -> float:
        """Goals plus ``shot_weight`` of each shot on target that did not score."""
        return self.goal + shot_weight * self.shot


class InContext(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """The credit of a case's plays decided in one scene context."""

    context: ContextKey
    credit: Credit


class CaseRecord(msgspec.Struct, frozen=True, omit_defaults=True, forbid_unknown_fields=True):
    """What the case base knows about a case: origin, the step it entered at, its credit.

    ``origin`` is ``authored`` (written by hand, or in the base before learning began),
    ``retained`` (learned from a successful play) or ``merged`` (authored, and a retained play
    merged into it). Its age is ``base.step - created``.
    """

    origin: Origin = "authored"
    created: Count = 0
    credit: Credit = Credit()
    contexts: Annotated[tuple[InContext, ...], msgspec.Meta(max_length=MAX_CONTEXTS)] = ()


def credited(credit: Credit, outcome: Outcome) -> Credit:
    """``credit`` with one more play that ended in ``outcome`` (an unknown outcome: QcbrError)."""
    if outcome not in OUTCOMES:
        raise QcbrError(f"unknown outcome {outcome!r} (expected one of {'|'.join(OUTCOMES)})")
    return msgspec.structs.replace(credit, **{outcome: getattr(credit, outcome) + 1})


def credited_in(record: CaseRecord, outcome: Outcome, context: str | None) -> CaseRecord:
    """``record`` with one more play that ended in ``outcome``, counted in all and, when a
    ``context`` is given, in that context (the least played context makes room, the first of
    equals, once :data:`MAX_CONTEXTS` are kept)."""
    total = credited(record.credit, outcome)
    if context is None:
        return msgspec.structs.replace(record, credit=total)
    contexts = list(record.contexts)
    at = next((i for i, c in enumerate(contexts) if c.context == context), None)
    if at is None:
        if len(contexts) >= MAX_CONTEXTS:
            del contexts[min(range(len(contexts)), key=lambda i: contexts[i].credit.uses)]
        contexts.append(InContext(context, credited(Credit(), outcome)))
    else:
        contexts[at] = InContext(context, credited(contexts[at].credit, outcome))
    return msgspec.structs.replace(record, credit=total, contexts=tuple(contexts))


def wilson(successes: float, n: int, z: float = Z) -> tuple[float, float]:
    """The Wilson score interval ``(low, high)`` of a success rate; ``(0.0, 1.0)`` when ``n`` is 0.

    ``successes`` may be fractional (half successes); the interval is then that of the rate
    ``successes / n`` with ``n`` trials. Both ends are clamped to [0, 1] against rounding.
    """
    if n <= 0:
        return 0.0, 1.0
    p = successes / n
    z2 = z * z
    centre = p + z2 / (2 * n)
    spread = z * math.sqrt(max(p * (1.0 - p), 0.0) / n + z2 / (4 * n * n))
    scale = 1.0 + z2 / n
    return max(0.0, (centre - spread) / scale), min(1.0, (centre + spread) / scale)


def utility(credit: Credit, shot_weight: float = SHOT_WEIGHT) -> float:
    """The Wilson lower bound (z = 1.96) of the success rate, success = goal and a shot on target
    ``shot_weight`` of a success; 0.0 for a case never used. In [0, 1]; grows with every goal."""
    return wilson(credit.successes_at(shot_weight), credit.uses)[0]


def failing(credit: Credit, min_uses: int, below: float, shot_weight: float = SHOT_WEIGHT) -> bool:
    """True when the case keeps failing: at least ``min_uses`` uses, and the Wilson upper bound
    (z = 1.96) of its success rate (a shot ``shot_weight`` of a success) is below ``below``."""
    n = credit.uses
    return n >= min_uses and n > 0 and wilson(credit.successes_at(shot_weight), n)[1] < below
