"""Sharing what a robot learned with its teammates: retained cases and credit, within a budget.

A learning robot with ``learning.share`` publishes :class:`CaseShare` messages on
``cross/<team>/<robot>/decision/learned``: the cases it retained and the outcomes it credited,
each sent once, oldest first, no faster than ``bytes_per_s`` on average (a token bucket of
``burst_bytes``; the size counted is the MessagePack encoding). Its teammates read them and learn
as if they had played the plays themselves: a shared case is retained (merged into a
near-duplicate, or added), a shared outcome credits the case of that id when they hold one (in
its scene context too, when both credit in context).

Every message is checked before use, for shape (by its type's bounds, on decoding) and meaning:
it must come from another robot of this team that plays in the launch (``team_robots``), and
every case it carries must be one its sender retained (the id ``retained-<team>-<robot>-...``),
so no robot can put a case under another's name. A message that fails is refused whole and
counted.

Sharing is opt-in: when a teammate's message is applied depends on when it arrives, so a
learning run that shares is not replayed tick for tick across launch modes (one that does not
share is).
"""

from __future__ import annotations

from collections import deque
from typing import Annotated, Optional

import msgspec

from cross.messages import Message
from qcbr.cases import Case
from qcbr.credit import ContextKey, Outcome

CaseId = Annotated[str, msgspec.Meta(min_length=1, max_length=200)]
MAX_CASES = 4  # per message: a case is some 400 bytes
MAX_CREDITS = 32


class ShareParams(msgspec.Struct, kw_only=True, frozen=True, forbid_unknown_fields=True):
    """``learning.share``: the average and the burst of the bytes this robot may send."""

    bytes_per_s: Annotated[float, msgspec.Meta(gt=0.0, le=2000.0)] = 500.0
    burst_bytes: Annotated[int, msgspec.Meta(ge=1024, le=16384)] = 4096


class CreditNote(msgspec.Struct, frozen=True, forbid_unknown_fields=True, omit_defaults=True):
    case: CaseId
    outcome: Outcome
    context: Optional[ContextKey] = None  # the scene context it was credited in, if any


class CaseShare(Message):
    """``cross/<team>/<robot>/decision/learned``: cases a robot retained, outcomes it credited."""

    team: Annotated[str, msgspec.Meta(min_length=1, max_length=32)]
    robot: Annotated[int, msgspec.Meta(ge=0, le=255)]
    cases: Annotated[list[Case], msgspec.Meta(max_length=MAX_CASES)] = []
    credits: Annotated[list[CreditNote], msgspec.Meta(max_length=MAX_CREDITS)] = []


def retained_prefix(team: str, robot: int) -> str:
    """How the ids of the cases ``robot`` retains begin (:class:`processes.learning.Learner`)."""
    return f"retained-{team}-{robot}-"


def refusal(share: CaseShare, team: str, robot: int, team_robots: list[int]) -> str:
    """Why ``share`` may not be used by ``robot`` of ``team`` ("" when it may)."""
    if share.team != team:
        return f"from team {share.team!r}"
    if share.robot == robot or share.robot not in team_robots:
        return f"from robot {share.robot}, not a teammate of this launch"
    prefix = retained_prefix(team, share.robot)
    stranger = next((c.id for c in share.cases if not c.id.startswith(prefix)), None)
    return "" if stranger is None else f"case {stranger!r} is not robot {share.robot}'s"


class Outbox:
    """What this robot has still to tell its teammates, and the budget it may spend."""

    def __init__(self, team: str, robot: int, params: ShareParams, period_s: float) -> None:
        self.team, self.robot, self.p, self.period_s = team, robot, params, period_s
        self.cases: deque[tuple[Case, int]] = deque()  # with its encoded size
        self.credits: deque[tuple[CreditNote, int]] = deque()
        self.tokens = float(params.burst_bytes)
        self.sent_bytes = self.sent_messages = self.dropped = 0
        self._empty = len(msgspec.msgpack.encode(CaseShare(team=team, robot=robot, tick=2**40, stamp_ns=2**62)))

    def tell_case(self, case: Case) -> None:
        self._queue(self.cases, case)

    def tell_credit(self, case_id: str, outcome: str, context: str | None = None) -> None:
        self._queue(self.credits, CreditNote(case_id, outcome, context))

    def _queue(self, queue: deque, item) -> None:
        size = len(msgspec.msgpack.encode(item))
        if self._empty + size + 8 > self.p.burst_bytes:  # could never be sent
            self.dropped += 1
        else:
            queue.append((item, size))

    def take(self) -> CaseShare | None:
        """The message to send this tick, if there is news and the budget allows it; called once
        per decision step (the bucket fills by ``bytes_per_s`` per simulated second). Cases go
        first, then as many credits as fit; a message that does not fit waits for the budget."""
        self.tokens = min(float(self.p.burst_bytes), self.tokens + self.p.bytes_per_s * self.period_s)
        room = self.tokens - self._empty - 8  # 8: the two lists' headers, at most
        cases = _fitting(self.cases, MAX_CASES, room)
        credits = _fitting(self.credits, MAX_CREDITS, room - sum(size for _, size in cases))
        if not (cases or credits):
            return None
        share = CaseShare(team=self.team, robot=self.robot, cases=[c for c, _ in cases],
                          credits=[n for n, _ in credits])
        size = len(msgspec.msgpack.encode(share))
        for _ in cases:
            self.cases.popleft()
        for _ in credits:
            self.credits.popleft()
        self.tokens -= size
        self.sent_bytes += size
        self.sent_messages += 1
        return share


def _fitting(queue: deque, most: int, room: float) -> list:
    """The first items of ``queue`` (at most ``most``) whose sizes fit in ``room`` bytes."""
    taken, used = [], 0
    for item, size in queue:
        if len(taken) == most or used + size > room:
            break
        taken.append((item, size))
        used += size
    return taken
