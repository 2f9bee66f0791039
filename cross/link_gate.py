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
each link its own socket, and the team hub tells links apart by their address), and more for a
handshake it sends again (:mod:`cross.link_flow`, which also says what else it repairs). It says
in the hub's log how each link went: held, admitted, opened (with its first datagrams), closed
or given up by zenoh.
"""

from __future__ import annotations

import contextlib
import logging
import selectors
import socket
import threading
import time
from collections.abc import Iterator

from cross import link_flow, link_listen

_DATAGRAM_BYTES = 65536
_IDLE_FLOW_S = 60.0  # an upstream socket no datagram crossed for this long belongs to a dead link
_POLL_S = 0.05  # how soon a held init-syn or an overdue handshake datagram is sent
_HOLD_S = 0.25  # a held init-syn released later than this may be answered after zenoh gave up
_LINK_CLOSE = bytes([0x03, 0x00])  # zenoh's Close of one link (not its session), reason "generic"
_log = logging.getLogger("cross.link_gate")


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
    at the start). Until then its datagrams are dropped, but for the latest init-syn: held, and
    sent when the gate admits new links within ``_HOLD_S`` (else its link is told to close, and
    zenoh tries anew), so that the first try after the TCP link comes back is not lost at the
    gate. What the gate repairs of a handshake once admitted: :mod:`cross.link_flow`."""

    def __init__(self, team: str) -> None:
        self.team = team
        self._local = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._local.bind(("127.0.0.1", 0))
        self.port: int = self._local.getsockname()[1]
        self.admits = False
        self.up: set[int] = set()  # the local ports of the UDP links zenoh has up through the gate
        self.passed = self.dropped = 0
        self._flows: dict[tuple, link_flow.Flow] = {}  # local link's address -> its way upstream
        self._owners: dict[socket.socket, tuple] = {}
        self._held: tuple[tuple, bytes, float] | None = None  # the latest init-syn no TCP link let pass
        self._held_links = 0  # links held since the gate last admitted (said once, then counted)
        self._selector = selectors.DefaultSelector()
        self._selector.register(self._local, selectors.EVENT_READ)
        self._stopping = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"udp-gate-{team}", daemon=True)
        self._thread.start()

    def _upstream(self, link: tuple) -> socket.socket | None:
        """A new socket to the team hub for ``link``, or None without a route."""
        host, port = _host_port(self.team)
        try:
            family, kind, proto, _, sockaddr = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)[0]
            upstream = socket.socket(family, kind, proto)
            upstream.connect(sockaddr)  # the team hub's answers only, and no route is an error now
        except OSError:
            return None
        self._owners[upstream] = link
        self._selector.register(upstream, selectors.EVENT_READ)
        return upstream

    def _admitted(self, link: tuple, now: float) -> link_flow.Flow | None:
        """A new way upstream for ``link``, if the gate admits new links and the team hub has a route."""
        if not self.admits or (upstream := self._upstream(link)) is None:
            return None
        self._forget_idle(now)
        for old, flow in self._flows.items():
            # zenoh tries one UDP link at a time: a new one means it gave up on those not up
            if flow.phase in ("init", "opening", "answered", "open") and old[1] not in self.up:
                _log.info("udp link :%s to %s given up by zenoh: %s", old[1], self.team, ", ".join(flow.trail))
                self._send_up(flow.abandon(_LINK_CLOSE))
                if flow.phase != "closed":
                    flow.phase = "given up"
        _log.info("udp link :%s to %s admitted", link[1], self.team)
        self._flows[link] = link_flow.Flow(upstream, lambda: self._upstream(link), now)
        return self._flows[link]

    def _forget(self, link: tuple) -> None:
        for upstream in self._flows.pop(link).spares:
            self._owners.pop(upstream)
            self._selector.unregister(upstream)
            upstream.close()

    def _forget_idle(self, now: float) -> None:
        for link in [k for k, flow in self._flows.items() if now - flow.last > _IDLE_FLOW_S]:
            self._forget(link)

    def _from_link(self, data: bytes, link: tuple, now: float) -> None:
        """A datagram of a local link, sent on upstream if its link is (or may be) admitted."""
        if (flow := self._flows.get(link)) is not None and flow.phase == "closed":
            self._forget(link)  # a closed link's address speaking again: a new link
            flow = None
        if flow is None and link_flow.kind_of(data) == "close":
            self.dropped += 1  # a link the gate never let through gives up: nothing to tell upstream
            return
        if flow is None and (flow := self._admitted(link, now)) is None:
            self.dropped += 1
            if not self.admits and link_flow.kind_of(data) == "init-syn":
                if not self._held_links:
                    _log.info("udp link :%s to %s held: no TCP link there", link[1], self.team)
                self._held, self._held_links = (link, data, now), self._held_links + 1
            return
        self._send_up(flow.from_link(data, now))
        if flow.phase == "closed":
            _log.info("udp link :%s to %s closed by zenoh: %s", link[1], self.team, ", ".join(flow.trail))

    def _from_team(self, source: socket.socket, data: bytes, now: float) -> None:
        """A datagram of the team hub, passed down to its link unless the link is closed."""
        link = self._owners[source]
        flow = self._flows[link]
        down, up = flow.from_team(source, data, now)
        if down:
            self._send(lambda d: self._local.sendto(d, link), data)
            if link_flow.kind_of(data) == "open-ack":
                _log.info("udp link :%s to %s opened: %s", link[1], self.team, ", ".join(flow.trail))
        else:
            self.dropped += 1
        if up:
            _log.info("udp link :%s to %s: the team hub still sends on it, its Close sent again (%d)",
                      link[1], self.team, flow.close_repeats)
        self._send_up(up)

    def _send_up(self, sends: list[link_flow.Send]) -> None:
        for upstream, data in sends:
            self._send(upstream.send, data)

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
        elif source in self._owners:
            self._from_team(source, data, now)

    def _tick(self, now: float) -> None:
        """The held init-syn released once the gate admits, and overdue handshake datagrams sent again."""
        if self._held is not None and self.admits:
            link, data, at = self._held
            if self._held_links > 1:
                _log.info("udp links to %s held while no TCP link was there: %d", self.team, self._held_links)
            self._held, self._held_links = None, 0
            if link in self._flows:
                pass  # it spoke again once the gate admitted, and went through
            elif now - at <= _HOLD_S:
                _log.info("udp link :%s to %s released after %.2f s", link[1], self.team, now - at)
                self._from_link(data, link, now)
            else:
                # too late to be answered in time: told to give up, zenoh tries anew (within its
                # retry period, half a second) instead of waiting out the rest of its second
                _log.info("udp link :%s to %s held %.2f s: told to try anew", link[1], self.team, now - at)
                self._send(lambda d: self._local.sendto(d, link), _LINK_CLOSE)
        for flow in list(self._flows.values()):
            self._send_up(flow.due(now))

    def _run(self) -> None:
        while not self._stopping.is_set():
            for key, _ in self._selector.select(_POLL_S):
                self._relay(key.fileobj)
            self._tick(time.monotonic())

    def close(self) -> None:
        """Stop relaying and release the sockets."""
        self._stopping.set()
        self._thread.join(timeout=5)
        for upstream in [self._local, *self._owners]:
            upstream.close()
        self._selector.close()


class Gates:
    """The gates of a hub's ``connect`` endpoints: each ``udp/<address>?rel=0`` paired with a
    ``tcp/<address>?rel=1`` (:func:`cross.links.paired`) is given one; and the relays of its
    ``listen`` endpoints: each ``udp/<address>`` paired with a ``tcp/<address>`` is given one
    (:class:`cross.link_listen.ListenRelay`, zenoh then listens on loopback behind it); the rest
    stay as they are (``endpoints``, ``listen``).

    Raises :class:`cross.config.ConfigError` if a relay cannot listen on its address."""

    def __init__(self, connect: list[str], listen: list[str] = ()) -> None:
        self.endpoints: list[str] = []
        self.listen: list[str] = []
        self.gates: dict[str, UdpGate] = {}  # TCP link destination (``ip:port``) -> its UDP link's gate
        self.relays: list[link_listen.ListenRelay] = []
        try:
            for endpoint in connect:
                address = endpoint.removeprefix("udp/").removesuffix("?rel=0")
                if endpoint == f"udp/{address}?rel=0" and f"tcp/{address}?rel=1" in connect:
                    gate = UdpGate(address)
                    self.gates.update(dict.fromkeys(_resolved(address), gate))
                    endpoint = f"udp/127.0.0.1:{gate.port}?rel=0"
                self.endpoints.append(endpoint)
            for endpoint in listen:
                address = endpoint.removeprefix("udp/")
                if endpoint == f"udp/{address}" and "?" not in address and f"tcp/{address}" in listen:
                    self.relays.append(link_listen.ListenRelay(address))
                    endpoint = f"udp/127.0.0.1:{self.relays[-1].port}"
                self.listen.append(endpoint)
        except BaseException:
            self.close()
            raise
        self._tcp_links: dict[UdpGate, set[str]] = {gate: set() for gate in self.gates.values()}
        self._lock = threading.Lock()

    def on_link(self, event) -> None:
        """A zenoh link event of the hub: a gate admits new links while a TCP link to its address is up."""
        dst, up = str(event.link.dst), "PUT" in str(event.kind)
        protocol, _, rest = dst.partition("/")
        address = rest.split("?")[0]
        for through in {g for g in self.gates.values() if protocol == "udp" and address == f"127.0.0.1:{g.port}"}:
            _log.info("zenoh udp link %s %s (through the gate)", event.link.src, "up" if up else "down")
            port = int(str(event.link.src).split("?")[0].rpartition(":")[2])
            (through.up.add if up else through.up.discard)(port)
        gate = self.gates.get(address) if protocol == "tcp" else None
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
        for gate in [*set(self.gates.values()), *self.relays]:
            gate.close()
