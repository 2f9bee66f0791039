"""The listening side of a UDP link (compose ``zenoh.best_effort_udp``): a relay on the hub's
public UDP port, in front of zenoh's UDP listener on loopback, that sends a link's open-ack
again when the link's open-syn comes again.

Why: zenoh sends each datagram of a UDP handshake once. When its open-ack is lost on the way
to the robot, the accepting hub has already taken the link for open and sends frames on it;
the robot's zenoh, still waiting for the open-ack, fails the link on the first frame, and the
try is lost (a second or so until the next one gets through, while the robot's best-effort
traffic rides its lossy TCP link). zenoh on this side ignores a second open-syn on a link it
has opened, so only this side can send the open-ack again. The robot's gate
(:mod:`cross.link_flow`) keeps the frames from its zenoh while its open-syn is unanswered and
sends the open-syn again; this relay answers it with the open-ack zenoh sent, byte for byte.

zenoh sees every UDP link from loopback (one socket of the relay per peer address), which the
access control does not look at: it judges sessions by their user (:mod:`cross.security`).
"""

from __future__ import annotations

import contextlib
import logging
import selectors
import socket
import threading
import time

from cross import link_flow
from cross.config import ConfigError

_DATAGRAM_BYTES = 65536
_IDLE_S = 60.0  # a peer no datagram came from or went to for this long has no live link
_MAX_PEERS = 256  # each peer holds a socket: a flood of new addresses must not take every descriptor
_POLL_S = 0.5  # how soon the relay notices it is told to stop
_log = logging.getLogger("cross.link_listen")


class _Peer:
    """One peer address's link: the socket that speaks for it to zenoh, and the open-syn that
    zenoh answered and its answer, kept until the peer shows its link is open."""

    def __init__(self, inner: socket.socket, now: float) -> None:
        self.inner, self.last = inner, now
        self.open_syn = self.open_ack = b""
        self.replays = 0


def _loopback_port() -> int:
    """A UDP port free on loopback for zenoh's listener to bind."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class ListenRelay:
    """Relays the datagrams sent to ``address`` (``host:port``, bound here) to zenoh's UDP
    listener on ``127.0.0.1:port`` and back, one loopback socket per peer address; an open-syn
    that comes again, the same bytes from the same peer, is answered with the open-ack zenoh
    sent for it (at most :data:`cross.link_flow.RESENDS` times) and not passed on."""

    def __init__(self, address: str) -> None:
        host, _, port = address.rpartition(":")
        try:
            family, kind, proto, _, sockaddr = socket.getaddrinfo(
                host.strip("[]") or None, int(port), type=socket.SOCK_DGRAM, flags=socket.AI_PASSIVE)[0]
            self._public = socket.socket(family, kind, proto)
        except (OSError, ValueError) as exc:
            raise ConfigError(f"udp/{address}: cannot listen there: {exc}") from None
        try:
            self._public.bind(sockaddr)
        except OSError as exc:
            self._public.close()
            raise ConfigError(f"udp/{address}: cannot listen there: {exc.strerror}") from None
        self.address = address
        self.port = _loopback_port()
        self.replayed = 0
        self._peers: dict[tuple, _Peer] = {}
        self._owners: dict[socket.socket, tuple] = {}
        self._selector = selectors.DefaultSelector()
        self._selector.register(self._public, selectors.EVENT_READ)
        self._stopping = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"udp-listen-{address}", daemon=True)
        self._thread.start()
        _log.info("udp/%s relayed to zenoh's listener on udp/127.0.0.1:%d", address, self.port)

    def _peer(self, address: tuple, now: float) -> _Peer | None:
        """The peer at ``address``, a new one if there is room."""
        if (peer := self._peers.get(address)) is not None:
            return peer
        for idle in [a for a, p in self._peers.items() if now - p.last > _IDLE_S]:
            self._forget(idle)
        if len(self._peers) >= _MAX_PEERS:
            return None
        inner = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        inner.connect(("127.0.0.1", self.port))  # zenoh's answers only
        self._owners[inner] = address
        self._selector.register(inner, selectors.EVENT_READ)
        self._peers[address] = _Peer(inner, now)
        return self._peers[address]

    def _forget(self, address: tuple) -> None:
        inner = self._peers.pop(address).inner
        self._owners.pop(inner)
        self._selector.unregister(inner)
        inner.close()

    def _from_peer(self, data: bytes, address: tuple, now: float) -> None:
        if (peer := self._peer(address, now)) is None:
            return
        peer.last = now
        kind = link_flow.kind_of(data)
        if kind == "open-syn" and data == peer.open_syn and peer.open_ack:
            if peer.replays < link_flow.RESENDS:
                peer.replays += 1
                self.replayed += 1
                _log.info("udp link from %s: open-syn again, its open-ack sent again (%d)", address, peer.replays)
                with contextlib.suppress(OSError):
                    self._public.sendto(peer.open_ack, address)
            return  # zenoh ignores a second open-syn on a link it has opened
        if kind in ("init-syn", "open-syn"):
            peer.open_syn, peer.open_ack, peer.replays = (data if kind == "open-syn" else b""), b"", 0
        elif kind != "close":
            peer.open_syn = peer.open_ack = b""  # the peer speaks on its link: it has the open-ack
        with contextlib.suppress(OSError):
            peer.inner.send(data)

    def _from_zenoh(self, inner: socket.socket, data: bytes, now: float) -> None:
        address = self._owners[inner]
        peer = self._peers[address]
        peer.last = now
        kind = link_flow.kind_of(data)
        if kind == "open-ack" and peer.open_syn:
            peer.open_ack = data
        elif kind == "close":
            peer.open_syn = peer.open_ack = b""
        with contextlib.suppress(OSError):
            self._public.sendto(data, address)

    def _run(self) -> None:
        while not self._stopping.is_set():
            for key, _ in self._selector.select(_POLL_S):
                try:
                    data, sender = key.fileobj.recvfrom(_DATAGRAM_BYTES)
                except OSError:
                    continue  # e.g. zenoh's listener gone while closing
                now = time.monotonic()
                if key.fileobj is self._public:
                    self._from_peer(data, sender, now)
                elif key.fileobj in self._owners:
                    self._from_zenoh(key.fileobj, data, now)

    def close(self) -> None:
        """Stop relaying and release the sockets."""
        self._stopping.set()
        self._thread.join(timeout=5)
        for sock in [self._public, *self._owners]:
            sock.close()
        self._selector.close()
