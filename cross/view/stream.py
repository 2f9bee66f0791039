"""The view stream's publisher: the simulator's process samples the match for ``cross view``.

A viewer that subscribes to every truth, pose, percept and intent of a lockstep match receives
hundreds of samples a second, and makes the launch encode and send each of them. The simulator's
process holds them all already, so :class:`ViewStream` publishes instead one
:class:`~cross.view.snapshot.ViewState` on ``cross/sim/view``, at most :data:`MAX_HZ` a second of
wall time, and only while another session subscribes (zenoh's matching status, as the bus's own
publishers use):

- **unmatched**, it costs one flag read per call of :meth:`ViewStream.offer`: the bus's tap is
  off, nothing is kept, nothing is encoded;
- **matched**, the bus's tap (:attr:`cross.bus.Bus.tap`) keeps the newest of each message this
  process publishes (a single-process launch's roles included) as the Struct itself, and zenoh
  subscribers on the roles' keys (pose, percepts, intent; other sessions only) keep the newest
  payloads of roles that run elsewhere, decoded only when a snapshot is taken. Both feed one
  :class:`~cross.view.live.MatchState`, the viewer's own, so a snapshot holds what the viewer's
  subscriptions would have given it.

Everything runs on the process's own thread, in :meth:`ViewStream.offer`, which the bridge calls
with its heartbeat check (every tick and every turn of its loop), except zenoh's callbacks, which
only store. Nothing is an input of any role: the lockstep run is the same with and without a viewer.
"""

from __future__ import annotations

import math
import time

import zenoh

from cross.bus import Bus
from cross.view.live import SIM_TOPICS, MatchState, Slots, robot_subscriptions
from cross.view.snapshot import VIEW_KEY, ViewState

MAX_HZ = 20.0
KEEPALIVE_S = 0.5
"""A snapshot goes out this often even when nothing changed (a paused match), so that a viewer
can tell a silent stream from a missing one."""


class RateCap:
    """At most one event per ``period_s`` in the long run: over any stretch of ``w`` seconds at
    most ``w / period_s + 1.5`` pass. A late event moves the schedule (``due``) by at most half a
    period, so events that come every period with a little jitter (a realtime match's ticks)
    all pass instead of every other one."""

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self.due = -math.inf

    def ready(self, now: float) -> bool:
        """Whether an event at ``now`` may pass; one that may is counted as passed."""
        if now < self.due:
            return False
        self.due = max(self.due, now - self.period_s / 2) + self.period_s
        return True


class ViewStream:
    """The view stream of the process whose bus is ``bus`` (see the module docstring)."""

    def __init__(self, bus: Bus, max_hz: float = MAX_HZ) -> None:
        self.bus = bus
        self._publisher = bus.publisher(VIEW_KEY, ViewState, lossless=False)
        self._cap = RateCap(1.0 / max_hz)
        self._state: MatchState | None = None
        self._slots: Slots | None = None
        self._subscribers: list = []
        self._fresh = False
        self._sent_at = -math.inf
        self.published = 0  # snapshots put, for tests and heartbeats
        self.tapped = 0  # messages the tap kept

    @property
    def active(self) -> bool:
        """Whether it keeps messages (someone subscribes to the stream)."""
        return self._state is not None

    def offer(self, now: float | None = None) -> None:
        """Start or stop as the stream's subscribers come and go, and publish a snapshot if one
        is due: a new truth or referee came and the rate cap lets it pass, or a keepalive is due."""
        matched = self._publisher.remote
        if matched != self.active:
            self._start() if matched else self._stop()
        if not matched:
            return
        now = time.monotonic() if now is None else now
        if (self._fresh or now - self._sent_at >= KEEPALIVE_S) and self._cap.ready(now):
            self._fresh = False
            state = self._state
            state.take(self._slots)  # the roles of other processes, decoded only now
            self._publisher.put(state.view(now))
            self._sent_at = now
            self.published += 1

    def _start(self) -> None:
        state = self._state = MatchState()
        self._slots = Slots(lambda: None)
        session = self.bus.session
        self._subscribers = [session.declare_subscriber(key, hand_off, allowed_origin=zenoh.Locality.REMOTE)
                             for key, hand_off in robot_subscriptions(self._slots)]

        def tap(key: str, message) -> None:
            if state.hear(key, message, time.monotonic()):
                self.tapped += 1
                # a snapshot follows a new truth (or referee) at once: its latency is the page's;
                # the roles' messages of a tick, which come after its truth, ride on the next
                self._fresh = self._fresh or key in SIM_TOPICS

        self.bus.tap = tap

    def _stop(self) -> None:
        """Forget everything: a viewer that comes later starts from what is new."""
        self.bus.tap = None
        for subscriber in self._subscribers:
            subscriber.undeclare()
        self._subscribers, self._state, self._slots = [], None, None
