"""One UDP link's way through the gate (:mod:`cross.link_gate`) to the team hub, and what the gate
does for its handshake behind a lossy radio.

zenoh opens a UDP link with four datagrams, each sent once: init-syn, init-ack, open-syn,
open-ack; the link is given one second (``cross.links``) and then tried anew half a second later.
Behind 20 % loss all four cross in about two tries of five (0.8⁴), and until one does the robot's
best-effort traffic rides its TCP link, where each lost segment stalls it (seconds of silence
on the team channel in the fault suite). The gate sees every datagram and the kind of the
zenoh message it starts with, so it repairs what it safely can:

- an init-syn with no answer after ``RESEND_S`` is sent again from a new upstream socket (the team
  hub takes a datagram from a known address for the link there, and a second init-syn on a link
  waiting for its open-syn fails that link; from a new address it is a new handshake). The first
  init-ack to come back, on whichever socket, is passed down, and that socket carries the link;
- an open-syn with no answer after ``RESEND_S`` is sent again on the same socket: zenoh on the
  team hub ignores a second one on a link it has opened, and the relay in front of its UDP
  listener (:mod:`cross.link_listen`) answers it with the open-ack zenoh sent;
- an open-ack lost behind the radio leaves the team hub sending on a link it takes for open:
  until the open-ack comes, what it sends there is kept from zenoh on this side, which would
  fail the link on the first frame; the open-syn sent again brings the open-ack again. When the
  last open-syn sent again is unanswered after ``RESEND_S`` too, the frames go down, and zenoh
  fails the try at once instead of at the end of its second;
- a Close zenoh sends on a link is sent again while the team hub still sends on it (that Close
  was lost), at most every ``CLOSE_REPEAT_S``; otherwise the team hub would send this robot's
  clock and sensors into the dead link until its lease expired, and refuse a new UDP link
  meanwhile (two links at most). zenoh gives a link up without a word when its second runs out,
  and the team hub may have taken it for open (every open-ack lost, or late): when zenoh tries
  a new link, the gate closes such an old one at the team hub, as zenoh would have.
"""

from __future__ import annotations

import math
import socket
from collections.abc import Callable

RESEND_S = 0.25  # the radio's round trip is 0.2 s; an answer later than this is taken for lost
RESENDS = 2  # each way, inside zenoh's one second for the whole handshake
CLOSE_REPEAT_S = 0.05  # the team hub sends every tick (50 ms): a repeat per datagram would flood
CLOSE_REPEATS = 40  # by then the team hub gives the link up by its lease anyway
_TRAIL = 10  # the first datagrams of a link kept to say how its handshake went
# zenoh's transport message ids (zenoh_protocol::transport::id); a UDP datagram starts with one
# (no length prefix, and no batch header without compression), the A flag marking an answer
_KINDS = {0: "oam", 1: "init", 2: "open", 3: "close", 4: "keep-alive", 5: "frame", 6: "fragment", 7: "join"}
_ACK = 0x20

Send = tuple[socket.socket, bytes]


def kind_of(datagram: bytes) -> str:
    """What the first zenoh transport message of a UDP link's ``datagram`` is: ``init-syn``,
    ``init-ack``, ``open-syn``, ``open-ack``, ``close``, ``frame``, ..."""
    if not datagram:
        return "empty"
    kind = _KINDS.get(datagram[0] & 0x1F, f"id-{datagram[0] & 0x1F}")
    if kind in ("init", "open"):
        kind += "-ack" if datagram[0] & _ACK else "-syn"
    return kind


class Flow:
    """A local UDP link's way upstream: the socket that carries it (``upstream``), spare sockets
    its init-syn was sent again from, and where its handshake stands (``phase``: ``new``,
    ``init`` (init-syn sent), ``opening`` (open-syn sent), ``open`` (answered), ``closed``
    (zenoh sent a Close on it)). ``spare`` opens one more upstream socket, or returns None."""

    def __init__(self, upstream: socket.socket, spare: Callable[[], socket.socket | None], now: float) -> None:
        self.upstream, self.spares, self._spare = upstream, [upstream], spare
        self.started = self.last = now
        self.phase = "new"
        self.trail: list[str] = []  # "+0.20 <-init-ack"
        self.resent = 0
        self._syn, self._sent_at = b"", -math.inf
        self.close: bytes | None = None
        self._close_at, self.close_repeats = -math.inf, 0

    def note(self, now: float, way: str, kind: str) -> None:
        self.last = now
        if len(self.trail) < _TRAIL:
            self.trail.append(f"+{now - self.started:.2f} {way}{kind}")

    def from_link(self, data: bytes, now: float) -> list[Send]:
        """What to send upstream for a datagram of the local link."""
        kind = kind_of(data)
        self.note(now, "->", kind)
        if kind in ("init-syn", "open-syn"):
            self.phase = "init" if kind == "init-syn" else "opening"
            self._syn, self._sent_at, self.resent = data, now, 0
        elif kind == "close":
            self.phase, self.close = "closed", data
        return [(self.upstream, data)]

    def from_team(self, source: socket.socket, data: bytes, now: float) -> tuple[bool, list[Send]]:
        """Whether a datagram of the team hub on ``source`` goes down to the local link, and what
        to send upstream for it."""
        kind = kind_of(data)
        if self.phase == "closed":
            self.note(now, "<-", kind)
            if kind == "close" or now - self._close_at < CLOSE_REPEAT_S or self.close_repeats >= CLOSE_REPEATS:
                return False, []  # never a Close for a Close: the two ends would trade them
            self._close_at, self.close_repeats = now, self.close_repeats + 1
            return False, [(self.upstream, self.close)]
        if source is not self.upstream:
            if not (self.phase == "init" and kind == "init-ack"):
                return False, []  # the handshake a spare socket began, answered after another's
            self.upstream = source  # the first init-ack: its socket carries the link
        if self.phase == "opening" and kind not in ("open-ack", "close") and (
                self.resent < RESENDS or now - self._sent_at < RESEND_S):
            # its open-ack was lost: zenoh would fail the link on this; the open-syn sent again
            # brings the open-ack again (cross.link_listen). Once the last one is unanswered too,
            # the frame goes down: zenoh fails the try at once rather than at the end of its second
            self.note(now, "<-", f"{kind} held back")
            return False, []
        self.note(now, "<-", kind)
        if self.phase in ("init", "opening"):
            self.phase = "open" if self.phase == "opening" else "answered"
        return True, []

    def abandon(self, close: bytes) -> list[Send]:
        """This link given up by zenoh without a word (its second ran out): a Close for the team
        hub if it may have taken the link for open (its open-syn went), sent again while the
        team hub still sends on it; nothing for a handshake that ended earlier."""
        if self.phase not in ("opening", "open"):
            return []
        self.phase, self.close = "closed", close
        self.trail.append("abandoned")
        return [(self.upstream, close)]

    def due(self, now: float) -> list[Send]:
        """A handshake datagram sent again if its answer is overdue."""
        if self.phase not in ("init", "opening") or now - self._sent_at < RESEND_S or self.resent >= RESENDS:
            return []
        if self.phase == "init":
            if (spare := self._spare()) is None:
                return []
            self.spares.append(spare)
            upstream = spare
        else:
            upstream = self.upstream
        self._sent_at, self.resent = now, self.resent + 1
        self.note(now, "->", f"{kind_of(self._syn)} again")
        return [(upstream, self._syn)]
