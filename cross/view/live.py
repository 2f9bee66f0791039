"""The live side of the view: what it hears of a running match, and the state frame it pushes.

The view's zenoh session only subscribes and queries. Zenoh's callbacks hand each sample to a
latest-value slot (:class:`Slots`) and, at most once per pushed frame, wake the push loop; the
decoding, the status queries and the JSON all happen on the view's own threads. What the view
hears (docs/view.md): the simulator's view stream ``cross/sim/view`` (:mod:`cross.view.snapshot`)
or, where none is published, ``cross/sim/truth``, ``cross/sim/referee`` and every robot's
``localization/pose``, ``vision/percepts`` and ``decision/intent`` (:mod:`cross.view.sources`
chooses); and the managers' status (queried once a second, as ``cross status`` does).

:class:`MatchState` is also what the simulator's process keeps to publish the stream
(:mod:`cross.view.stream`), so a snapshot holds exactly what the viewer's own subscriptions would
have given it.
"""

from __future__ import annotations

import itertools
import time
from collections import deque
from collections.abc import Callable

import msgspec
import zenoh

from cross import keys
from cross.codec import Decoder
from cross.messages import Intent, Message, Percepts, Pose, Referee, Status, Truth
from cross.view.snapshot import MAX_ROBOT_NUMBER, MAX_ROBOTS, MAX_TEAM_LENGTH, VIEW_KEY, ViewRobot, ViewState

ROBOT_TOPICS: dict[tuple[str, str], tuple[str, type[Message]]] = {
    ("localization", "pose"): ("pose", Pose),
    ("vision", "percepts"): ("percepts", Percepts),
    ("decision", "intent"): ("intent", Intent),
}
SIM_TOPICS: dict[str, tuple[str, type[Message]]] = {keys.SIM_TRUTH: ("truth", Truth),
                                                   keys.SIM_REFEREE: ("referee", Referee)}
STATUS_PERIOD_S = 1.0
_UNKNOWN = object()
KEPT_INTENTS = 512  # intents held between two frames: a lockstep match may send hundreds a second


def sim_subscriptions(slots: "Slots") -> list[tuple[str, Callable[[zenoh.Sample], None]]]:
    """The simulator's keys the view reads without a stream (truth, referee), each with its callback."""
    return [(key, slots.hand_off) for key in SIM_TOPICS]


def robot_subscriptions(slots: "Slots") -> list[tuple[str, Callable[[zenoh.Sample], None]]]:
    """Every robot's keys the view reads without a stream (pose, percepts, intent), each with its callback."""
    return [(keys.data_pattern(role=role, topic=topic), slots.hand_off_kept if name == "intent" else slots.hand_off)
            for (role, topic), (name, _) in ROBOT_TOPICS.items()]


def subscriptions(slots: "Slots") -> list[tuple[str, Callable[[zenoh.Sample], None]]]:
    """Every key expression the view may subscribe to (the stream's first), each with its callback."""
    return [(VIEW_KEY, slots.hand_off), *sim_subscriptions(slots), *robot_subscriptions(slots)]


class Slots:
    """The newest sample of each key. :meth:`hand_off` runs in zenoh's callback threads and only
    stores; it calls ``wake`` once until the reader takes what is new (a thread-safe wake-up of
    the push loop), so a fast lockstep match wakes the view at most once per frame."""

    def __init__(self, wake: Callable[[], None]) -> None:
        self._latest: dict[str, tuple[int, bytes, str]] = {}
        self._numbers = itertools.count(1)  # next() on a count is atomic in CPython
        self._wake = wake
        self._woken = False
        self.kept: deque[tuple[str, bytes, str]] = deque(maxlen=KEPT_INTENTS)

    def hand_off(self, sample: zenoh.Sample) -> None:
        self.store(str(sample.key_expr), sample.payload.to_bytes(), str(sample.encoding))

    def hand_off_kept(self, sample: zenoh.Sample) -> None:
        """:meth:`hand_off`, and every sample also queued in :attr:`kept`: a retrieval's
        explanation rides on one intent only, which a newer intent must not hide."""
        self.store(str(sample.key_expr), sample.payload.to_bytes(), str(sample.encoding), kept=True)

    def store(self, key: str, payload: bytes, encoding: str, kept: bool = False) -> None:
        """Keep ``payload`` as the newest of ``key`` (and queue it in :attr:`kept` if ``kept``)."""
        if kept:
            self.kept.append((key, payload, encoding))
        self._latest[key] = (next(self._numbers), payload, encoding)
        if not self._woken:
            self._woken = True
            self._wake()

    def rearm(self) -> None:
        """Let the next sample wake the reader again without reading anything."""
        self._woken = False

    def newer_than(self, seen: int) -> list[tuple[str, int, bytes, str]]:
        """Every (key, number, payload, encoding) stored after number ``seen``."""
        self._woken = False  # before reading: a sample stored from now on wakes the loop again
        return [(key, n, payload, enc) for key, (n, payload, enc) in list(self._latest.items()) if n > seen]


Place = tuple[tuple[str, int] | None, str, type[Message]]
"""Where a key's messages go in :class:`MatchState`: (team and robot, or None for the
simulator's), the field's name, the message type."""
_PLACES_KEPT = 4096  # keys whose place is remembered (a match has a few dozen)


def place_of(key: str) -> Place | None:
    """Where the view keeps the messages of ``key``, or None if it shows none of them."""
    if key in SIM_TOPICS:
        return (None, *SIM_TOPICS[key])
    parts = key.split("/")
    if len(parts) != 5 or not parts[2].isdigit() or (parts[3], parts[4]) not in ROBOT_TOPICS:
        return None
    try:  # a team the contract cannot name, or an absurd robot number, would spoil a whole snapshot
        team = keys.team_chunk(parts[1])
    except keys.KeyChunkError:
        return None
    if int(parts[2]) > MAX_ROBOT_NUMBER or len(team) > MAX_TEAM_LENGTH:
        return None
    return ((team, int(parts[2])), *ROBOT_TOPICS[(parts[3], parts[4])])


class MatchState:
    """The newest decoded message of each kind, and the frame the page draws from them.

    Three things feed it: raw samples (:meth:`take`, the viewer's own subscriptions), decoded
    messages (:meth:`hear`, the simulator's process, which holds them already) and stream
    snapshots (:meth:`take_view`, from a :class:`~cross.view.snapshot.ViewState`, which
    :meth:`view` makes). The frame is the same whichever fed it."""

    def __init__(self) -> None:
        self.decoder = Decoder()
        self._status_decoder = Decoder()  # poll_status runs on another thread
        self.seen = 0
        self.sim: dict[str, Message] = {}
        self.robots: dict[tuple[str, int], dict[str, tuple[float, Message]]] = {}
        self.retrieved: dict[tuple[str, int], tuple[float, Intent]] = {}  # each robot's last retrieval
        self.status: list[Status] = []
        self.status_at: float | None = None
        self.view_robots: int | None = None  # robots in the newest stream snapshot, None before one
        self.source = "messages"  # what the viewer reads: "stream", "stream+messages" or "messages"
        self._places: dict[str, Place | None] = {}

    def _place(self, key: str) -> Place | None:
        if (place := self._places.get(key, _UNKNOWN)) is _UNKNOWN:
            place = place_of(key)
            if len(self._places) < _PLACES_KEPT:
                self._places[key] = place
        return place

    def hear(self, key: str, message: Message, now: float) -> bool:
        """Keep ``message`` (of the type :func:`place_of` names) as the newest of ``key``;
        whether it was kept (a key the view shows nothing of is ignored)."""
        if (place := self._place(key)) is None:
            return False
        robot, name, _ = place
        if robot is None:
            self.sim[name] = message
            return True
        self.robots.setdefault(robot, {})[name] = (now, message)
        if name == "intent" and message.retrieval is not None:
            self.retrieved[robot] = (now, message)
        return True

    def take(self, slots: Slots) -> None:
        """Decode what is new in ``slots`` (a payload that does not decode is counted and dropped)."""
        now = time.monotonic()
        for key, number, payload, encoding in slots.newer_than(self.seen):
            self.seen = max(self.seen, number)
            if key == VIEW_KEY:
                if (view := self.decoder.decode(key, payload, ViewState, encoding)) is not None:
                    self.take_view(view, now)
            elif (place := self._place(key)) is not None and place[1] != "intent":  # intents: below
                if (msg := self.decoder.decode(key, payload, place[2], encoding)) is not None:
                    self.hear(key, msg, now)
        while slots.kept:  # every intent since the last frame, oldest first
            key, payload, encoding = slots.kept.popleft()
            if (place := self._place(key)) is None or place[1] != "intent":
                continue
            if (intent := self.decoder.decode(key, payload, Intent, encoding)) is not None:
                self.hear(key, intent, now)

    def take_view(self, view: ViewState, now: float) -> None:
        """Keep what a stream snapshot holds, each message as old as the snapshot says."""
        for name, message in (("truth", view.truth), ("referee", view.referee)):
            if message is not None:
                self.sim[name] = message
        for entry in view.robots:
            robot = (entry.team, entry.robot)
            fields = self.robots.setdefault(robot, {})
            for name in ("pose", "percepts", "intent"):
                if (message := getattr(entry, name)) is not None:
                    fields[name] = (now - entry.age_s.get(name, 0.0), message)
            if entry.retrieved is not None:
                self.retrieved[robot] = (now - entry.age_s.get("retrieved", 0.0), entry.retrieved)
        self.view_robots = len(view.robots)

    def view(self, now: float) -> ViewState:
        """A snapshot of everything kept, for the stream; ``now`` is the clock :meth:`hear` was given."""
        robots = []
        for (team, robot), fields in sorted(self.robots.items()):
            ages = {name: max(0.0, now - at) for name, (at, _) in fields.items()}
            kept = self.retrieved.get((team, robot))
            if kept is not None:
                ages["retrieved"] = max(0.0, now - kept[0])
            robots.append(ViewRobot(team=team, robot=robot, retrieved=None if kept is None else kept[1], age_s=ages,
                                    **{name: message for name, (_, message) in fields.items()}))
        truth = self.sim.get("truth")
        return ViewState(tick=-1 if truth is None else truth.tick, stamp_ns=time.time_ns(), truth=truth,
                         referee=self.sim.get("referee"), robots=robots[:MAX_ROBOTS])

    def poll_status(self, session: zenoh.Session, manager: str = "*", timeout_s: float = 1.0) -> None:
        """Ask every manager for its status (blocking: run it off the push loop's thread)."""
        found = []
        for reply in session.get(keys.manager_status_key(manager), timeout=timeout_s):
            if reply.ok is not None:
                sample = reply.ok
                status = self._status_decoder.decode(
                    str(sample.key_expr), sample.payload.to_bytes(), Status, str(sample.encoding))
                if status is not None:
                    found.append(status)
        self.status = sorted(found, key=lambda s: s.manager)
        self.status_at = time.monotonic()

    def frame(self) -> bytes:
        """The state frame as JSON: the newest truth and referee, each robot's pose, percepts and
        intent with their ages, the managers' status with its age, and the send time."""
        now = time.monotonic()
        robots = []
        for (team, robot), fields in sorted(self.robots.items()):
            ages = {name: round(now - at, 3) for name, (at, _) in fields.items()}
            entry = {"team": team, "robot": robot, **{name: msg for name, (_, msg) in fields.items()}}
            if (kept := self.retrieved.get((team, robot))) is not None:
                entry["retrieved"], ages["retrieved"] = kept[1], round(now - kept[0], 3)
            robots.append({**entry, "age_s": ages})
        return msgspec.json.encode({
            "type": "state", "sent_ns": time.time_ns(), "truth": self.sim.get("truth"),
            "referee": self.sim.get("referee"), "robots": robots, "status": self.status,
            "status_age_s": None if self.status_at is None else round(now - self.status_at, 3),
            "refused": self.decoder.total_errors + self._status_decoder.total_errors, "source": self.source,
        })
