"""Which keys ``cross view`` subscribes to: the simulator's view stream, or every message.

- The stream, ``cross/sim/view`` (:mod:`cross.view.snapshot`), is subscribed while a page
  watches: a simulator publishes it only while someone subscribes, at most 20 snapshots a second.
- **stream**: while snapshots come (a simulator sends one at least every
  :data:`~cross.view.stream.KEEPALIVE_S`), nothing else is subscribed.
- **messages**: no snapshot within :data:`STREAM_WAIT_S` of the start, or none for
  :data:`STREAM_SILENT_S` (no simulator: deployed robots; or one that ended or hangs): the
  truth, the referee and every robot's pose, percepts and intent, as the view read before
  there was a stream. A stream that comes back is taken again.
- **stream+messages**: snapshots that carry no robot for :data:`BELIEFS_WAIT_S` while pages
  watch (a simulator that cannot hear the roles: in a secure launch ``sim`` receives only
  commands and heads): the robots' keys besides; dropped once a snapshot carries robots.
- **none**: no page connected for :data:`UNWATCHED_S` (from the start, or since the last one
  left): nothing is subscribed, so the match sends the viewer nothing; the next page starts again
  from the stream's first chance.

Each change is printed on stderr (``view: source stream``) and named in every frame's
``source``. :meth:`Sources.choose` runs on the viewer's event loop; zenoh's callbacks only store.
"""

from __future__ import annotations

import sys
import time

import zenoh

from cross.view.live import MatchState, Slots, robot_subscriptions, sim_subscriptions
from cross.view.snapshot import VIEW_KEY

STREAM_WAIT_S = 1.5
STREAM_SILENT_S = 5.0  # longer than a bridge may pause between ticks (building a trial's world)
BELIEFS_WAIT_S = 5.0
UNWATCHED_S = 5.0
CHOOSE_PERIOD_S = 0.2


class Sources:
    """The viewer's subscriptions on ``session``, feeding ``slots``, as ``state`` and time say."""

    def __init__(self, session: zenoh.Session, slots: Slots, state: MatchState) -> None:
        self.session, self.slots, self.state = session, slots, state
        self.started = time.monotonic()
        self.heard_at: float | None = None  # the newest snapshot's arrival (zenoh's thread writes it)
        self._empty_since: float | None = None
        self._declared: dict[str, list] = {"sim": [], "robots": []}
        self.source: str | None = None
        self._watched_at = self.started  # a page has this long to come after the start
        self._stream = session.declare_subscriber(VIEW_KEY, self._heard)

    def _heard(self, sample: zenoh.Sample) -> None:
        self.heard_at = time.monotonic()
        self.slots.hand_off(sample)

    def choose(self, now: float | None = None, watched: bool = True) -> str | None:
        """Subscribe to what the stream's presence and content call for, or to nothing when no
        page has ``watched`` for :data:`UNWATCHED_S`; the source in use (None while the stream
        still has its first chance)."""
        now = time.monotonic() if now is None else now
        if watched:
            self._watched_at = now
        elif now - self._watched_at >= UNWATCHED_S:
            return self._rest()
        if self._stream is None:  # a page came back: the stream has its first chance again
            self.started, self.heard_at, self._empty_since, self.state.view_robots = now, None, None, None
            self._stream = self.session.declare_subscriber(VIEW_KEY, self._heard)
        heard = self.heard_at
        if heard is None and now - self.started < STREAM_WAIT_S:
            return None
        if heard is None or now - heard >= STREAM_SILENT_S:
            self._empty_since = None
            return self._use("messages", sim=True, robots=True)
        robots = self.state.view_robots  # None until a page watched and a snapshot was decoded
        if robots is None or robots > 0:
            self._empty_since = None
            return self._use("stream", sim=False, robots=False)
        self._empty_since = now if self._empty_since is None else self._empty_since
        empty_long = now - self._empty_since >= BELIEFS_WAIT_S
        return self._use("stream+messages" if empty_long else "stream", sim=False, robots=empty_long)

    def _rest(self) -> str:
        """No page watches: subscribe to nothing, so that the match sends the viewer nothing."""
        if self._stream is not None:
            self._stream.undeclare()
            self._stream = None
        return self._use("none", sim=False, robots=False)

    def _use(self, source: str, sim: bool, robots: bool) -> str:
        self._declare("sim", sim_subscriptions if sim else None)
        self._declare("robots", robot_subscriptions if robots else None)
        if source != self.source:
            self.source = self.state.source = source
            print(f"view: source {source}", file=sys.stderr, flush=True)
        return source

    def _declare(self, group: str, subscriptions) -> None:
        declared = self._declared[group]
        if subscriptions is None:
            for subscriber in declared:
                subscriber.undeclare()
            declared.clear()
        elif not declared:
            declared += [self.session.declare_subscriber(key, hand_off) for key, hand_off in subscriptions(self.slots)]

    def close(self) -> None:
        """Undeclare every subscriber."""
        self._declare("sim", None)
        self._declare("robots", None)
        if self._stream is not None:
            self._stream.undeclare()
