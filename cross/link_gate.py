"""The UDP link's gate (compose ``zenoh.best_effort_udp``): a hub's UDP link to the team hub may
start only while its TCP link to the same hub is up.

Why: zenoh puts a message on the link that matches its reliability and, when there is none, on
any link of the transport. A transport whose only link is the UDP one (its handshake finished
before the TCP one's, or the TCP link's lease expired first) sends its reliable control messages
over it: the routers' link-state and the declarations of subscribers, queryables and tokens.
Lost behind a lossy radio, they are never sent again, and the two hubs route nothing to each
other (zenoh logs ``Received LinkState ... with unknown link mapping`` and ``Subscriber from
unknown router``) until the transport closes, which a live UDP link delays indefinitely. So the
hub's UDP endpoint is pointed at a gate on loopback that relays the datagrams of a new UDP link
(a new local socket) to the team hub's UDP port only while the hub has a TCP link there: the
transport always opens on TCP, on both hubs (the team hub sees no UDP handshake before the TCP
transport is up). A link already started keeps passing when the TCP link is lost: starving it
too would close the transport behind every retransmission stall longer than the lease, a second
or two of silence each time, where the UDP link keeps the best-effort traffic flowing while the
TCP link comes back (what is sent reliably in between is not repaired: docs/operations.md).

The gate is a thread of the hub's process; one upstream socket per local UDP link (zenoh gives
each link its own socket, and the team hub tells links apart by their address).
"""

from __future__ import annotations

import contextlib
import logging
import selectors
import socket
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field

_DATAGRAM_BYTES = 65536
_IDLE_FLOW_S = 60.0  # an upstream socket no datagram crossed for this long belongs to a dead link
_POLL_S = 0.2
_TRAIL = 8  # the first datagrams of a link kept to say how its handshake went
# zenoh's transport message ids (zenoh_protocol::transport::id); a UDP datagram starts with one
# (no length prefix, and no batch header without compression), the A flag marking an answer
_KINDS = {0: "oam", 1: "init", 2: "open", 3: "close", 4: "keep-alive", 5: "frame", 6: "fragment", 7: "join"}
_ACK = 0x20
_log = logging.getLogger("cross.link_gate")


def kind_of(datagram: bytes) -> str:
    """What the first zenoh transport message of a UDP link's ``datagram`` is: ``init-syn``,
    ``init-ack``, ``open-syn``, ``open-ack``, ``close``, ``frame``, ..."""
    if not datagram:
        return "empty"
    kind = _KINDS.get(datagram[0] & 0x1F, f"id-{datagram[0] & 0x1F}")
    if kind in ("init", "open"):
        kind += "-ack" if datagram[0] & _ACK else "-syn"
    return kind


def _host_port(address: str) -> tuple[str, int]:
    host, _, port = address.rpartition(":")
    return host.strip("[]"), int(port)


def _resolved(address: str) -> set[str]:
    """``address`` (``host:port``) as zenoh names a link's destination: each of its IP addresses."""
    host, port = _host_port(address)
    names = {address}
    with contextlib.suppress(OSError):
        for family, _, _, _, sockaddr in socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM):
            ip = sockaddr[0]
            names.add(f"[{ip}]:{port}" if family == socket.AF_INET6 else f"{ip}:{port}")
    return names


@dataclass
class _Flow:
    """One local UDP link's way to the team hub: its own upstream socket, and what crossed it."""

    upstream: socket.socket
    started: float
    last: float
    trail: list[str] = field(default_factory=list)  # its first datagrams: "+0.20 <-init-ack"
    close: bytes | None = None  # the Close zenoh sent on it: the link is gone on this side

    def note(self, now: float, way: str, kind: str) -> None:
        self.last = now
        if len(self.trail) < _TRAIL:
            self.trail.append(f"+{now - self.started:.2f} {way}{kind}")


class UdpGate:
    """Relays datagrams between local UDP links (sent to ``port`` on loopback) and ``team``
    (``host:port``), both ways; a link not seen before is admitted only while ``admits`` (False
    at the start), and its datagrams are dropped until then. A link zenoh closed (it sent a
    Close) passes nothing more down."""

    def __init__(self, team: str) -> None:
        self.team = team
        self._local = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._local.bind(("127.0.0.1", 0))
        self.port: int = self._local.getsockname()[1]
        self.admits = False
        self.passed = self.dropped = 0
        self._flows: dict[tuple, _Flow] = {}  # local link's address -> its way upstream
        self._owners: dict[socket.socket, tuple] = {}
        self._refused: set[tuple] = set()  # links told once that they wait for a TCP link
        self._selector = selectors.DefaultSelector()
        self._selector.register(self._local, selectors.EVENT_READ)
        self._stopping = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"udp-gate-{team}", daemon=True)
        self._thread.start()

    def _admitted(self, link: tuple, now: float) -> _Flow | None:
        """A new way upstream for ``link``, if the gate admits new links and the team hub has a route."""
        if not self.admits:
            if link not in self._refused:
                self._refused.add(link)
                _log.info("udp link :%s to %s held: no TCP link there", link[1], self.team)
            return None
        self._refused.clear()
        host, port = _host_port(self.team)
        try:
            family, kind, proto, _, sockaddr = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)[0]
            upstream = socket.socket(family, kind, proto)
            upstream.connect(sockaddr)  # the team hub's answers only, and no route is an error now
        except OSError:
            return None
        self._forget_idle(now)
        self._flows[link], self._owners[upstream] = _Flow(upstream, now, now), link
        self._selector.register(upstream, selectors.EVENT_READ)
        return self._flows[link]

    def _forget(self, link: tuple) -> None:
        flow = self._flows.pop(link)
        self._owners.pop(flow.upstream)
        self._selector.unregister(flow.upstream)
        flow.upstream.close()

    def _forget_idle(self, now: float) -> None:
        for link in [k for k, flow in self._flows.items() if now - flow.last > _IDLE_FLOW_S]:
            self._forget(link)

    def _from_link(self, data: bytes, link: tuple, now: float) -> None:
        """A datagram of a local link, sent on upstream if its link is (or may be) admitted."""
        if (flow := self._flows.get(link)) is not None and flow.close is not None:
            self._forget(link)  # a closed link's address speaking again: a new link
            flow = None
        if flow is None and (flow := self._admitted(link, now)) is None:
            self.dropped += 1
            return
        kind = kind_of(data)
        flow.note(now, "->", kind)
        if kind == "close":
            flow.close = data
            _log.info("udp link :%s to %s closed by zenoh: %s", link[1], self.team, ", ".join(flow.trail))
        self._send(flow.upstream.send, data)

    def _from_team(self, data: bytes, flow: _Flow, link: tuple, now: float) -> None:
        """A datagram of the team hub on ``link``'s way, passed down unless the link is closed."""
        kind = kind_of(data)
        flow.note(now, "<-", kind)
        if kind == "open-ack":
            _log.info("udp link :%s to %s opened: %s", link[1], self.team, ", ".join(flow.trail))
        if flow.close is None:
            self._send(lambda d: self._local.sendto(d, link), data)
            return
        self.dropped += 1  # the link is gone on this side

    def _send(self, send, data: bytes) -> None:
        try:
            send(data)
            self.passed += 1
        except OSError:
            self.dropped += 1  # no route while the network is down: a lost datagram

    def _relay(self, source: socket.socket) -> None:
        try:
            data, sender = source.recvfrom(_DATAGRAM_BYTES)
        except OSError:
            return  # e.g. the team hub's port unreachable: its next datagram says more
        now = time.monotonic()
        if source is self._local:
            self._from_link(data, sender, now)
        elif (link := self._owners.get(source)) is not None:
            self._from_team(data, self._flows[link], link, now)

    def _run(self) -> None:
        while not self._stopping.is_set():
            for key, _ in self._selector.select(_POLL_S):
                self._relay(key.fileobj)

    def close(self) -> None:
        """Stop relaying and release the sockets."""
        self._stopping.set()
        self._thread.join(timeout=5)
        for flow in [self._local, *self._owners]:
            flow.close()
        self._selector.close()


class Gates:
    """The gates of a hub's ``connect`` endpoints: each ``udp/<address>?rel=0`` paired with a
    ``tcp/<address>?rel=1`` (:func:`cross.links.paired`) is given one; the rest stay as they are."""

    def __init__(self, connect: list[str]) -> None:
        self.endpoints: list[str] = []
        self.gates: dict[str, UdpGate] = {}  # TCP link destination (``ip:port``) -> its UDP link's gate
        for endpoint in connect:
            address = endpoint.removeprefix("udp/").removesuffix("?rel=0")
            if endpoint == f"udp/{address}?rel=0" and f"tcp/{address}?rel=1" in connect:
                gate = UdpGate(address)
                self.gates.update(dict.fromkeys(_resolved(address), gate))
                endpoint = f"udp/127.0.0.1:{gate.port}?rel=0"
            self.endpoints.append(endpoint)
        self._tcp_links: dict[UdpGate, set[str]] = {gate: set() for gate in self.gates.values()}
        self._lock = threading.Lock()

    def on_link(self, event) -> None:
        """A zenoh link event of the hub: a gate admits new links while a TCP link to its address is up."""
        dst, up = str(event.link.dst), "PUT" in str(event.kind)
        protocol, _, rest = dst.partition("/")
        address = rest.split("?")[0]
        gate = self.gates.get(address) if protocol == "tcp" else None
        if protocol == "udp" and any(address == f"127.0.0.1:{g.port}" for g in self.gates.values()):
            _log.info("zenoh udp link %s %s (through the gate)", event.link.src, "up" if up else "down")
        if gate is None:
            return
        _log.info("zenoh tcp link %s to %s %s", event.link.src, address, "up" if up else "down")
        with self._lock:
            links = self._tcp_links[gate]
            if up:
                links.add(str(event.link.src))
            else:
                links.discard(str(event.link.src))
            gate.admits = bool(links)

    @contextlib.contextmanager
    def following(self, session) -> Iterator[Gates]:
        """Gates that follow ``session``'s TCP links until the block exits, then closed."""
        try:
            if self.gates:
                listener = session.info.declare_link_events_listener(self.on_link, history=True)
            yield self
            if self.gates:
                listener.undeclare()
        finally:
            self.close()

    def close(self) -> None:
        for gate in set(self.gates.values()):
            gate.close()
