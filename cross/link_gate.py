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
import selectors
import socket
import threading
import time
from collections.abc import Iterator

_DATAGRAM_BYTES = 65536
_IDLE_FLOW_S = 60.0  # an upstream socket no datagram crossed for this long belongs to a dead link
_POLL_S = 0.2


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


class UdpGate:
    """Relays datagrams between local UDP links (sent to ``port`` on loopback) and ``team``
    (``host:port``), both ways; a link not seen before is admitted only while ``admits`` (False
    at the start), and its datagrams are dropped until then."""

    def __init__(self, team: str) -> None:
        self.team = team
        self._local = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._local.bind(("127.0.0.1", 0))
        self.port: int = self._local.getsockname()[1]
        self.admits = False
        self.passed = self.dropped = 0
        self._flows: dict[tuple, socket.socket] = {}  # local link's address -> its upstream socket
        self._owners: dict[socket.socket, tuple] = {}
        self._last: dict[tuple, float] = {}
        self._selector = selectors.DefaultSelector()
        self._selector.register(self._local, selectors.EVENT_READ)
        self._stopping = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"udp-gate-{team}", daemon=True)
        self._thread.start()

    def _upstream(self, link: tuple) -> socket.socket | None:
        if (flow := self._flows.get(link)) is not None:
            return flow
        host, port = _host_port(self.team)
        try:
            family, kind, proto, _, sockaddr = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)[0]
            flow = socket.socket(family, kind, proto)
            flow.connect(sockaddr)  # the team hub's answers only, and no route is an error now
        except OSError:
            return None
        self._forget_idle(time.monotonic())
        self._flows[link], self._owners[flow] = flow, link
        self._selector.register(flow, selectors.EVENT_READ)
        return flow

    def _forget_idle(self, now: float) -> None:
        for link in [k for k, at in self._last.items() if now - at > _IDLE_FLOW_S]:
            self._last.pop(link)
            if (flow := self._flows.pop(link, None)) is None:
                continue
            self._owners.pop(flow)
            self._selector.unregister(flow)
            flow.close()

    def _relay(self, source: socket.socket) -> None:
        try:
            data, sender = source.recvfrom(_DATAGRAM_BYTES)
        except OSError:
            return  # e.g. the team hub's port unreachable: its next datagram says more
        link = sender if source is self._local else self._owners.get(source)
        if source is self._local:
            flow = self._flows.get(link) or (self._upstream(link) if self.admits else None)
        else:
            flow = source
        if link is None or flow is None:
            self.dropped += 1
            return
        self._last[link] = time.monotonic()
        try:
            if source is self._local:
                flow.send(data)
            else:
                self._local.sendto(data, link)
            self.passed += 1
        except OSError:
            self.dropped += 1  # no route while the network is down: a lost datagram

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
        dst = str(event.link.dst)
        protocol, _, rest = dst.partition("/")
        gate = self.gates.get(rest.split("?")[0]) if protocol == "tcp" else None
        if gate is None:
            return
        with self._lock:
            links = self._tcp_links[gate]
            if "PUT" in str(event.kind):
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
