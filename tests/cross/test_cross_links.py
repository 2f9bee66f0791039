"""Lossy links (cross.links, compose ``zenoh.best_effort_udp``): a UDP link beside each TCP one,
which best-effort keys take while reliable traffic keeps TCP; refused where it cannot be safe."""

from __future__ import annotations

import json
import math
import selectors
import signal
import socket
import statistics
import subprocess
import sys
import threading
import time
from collections import deque
from pathlib import Path

import msgspec
import pytest
import zenoh
from hypothesis import given
from hypothesis import strategies as st

from cross import compose, link_flow, link_gate, link_listen, links
from cross.config import ConfigError, SessionConfig, from_env, to_env
from cross.session import open_session
from cross_harness import child_env

ROOT = Path(__file__).resolve().parents[2]
ROBOT = ROOT / "compose" / "robot.toml"
NETPROXY = str(ROOT / "tests" / "netproxy.py")

_hosts = st.sampled_from(["127.0.0.1", "10.77.0.1", "[::1]", "robot-2.local"])
_endpoint = st.one_of(
    st.builds(lambda h, p: f"tcp/{h}:{p}", _hosts, st.integers(0, 65535)),
    st.builds(lambda h, p: f"tls/{h}:{p}", _hosts, st.integers(0, 65535)),
    st.builds(lambda h, p: f"tcp/{h}:{p}?rel=1", _hosts, st.integers(0, 65535)),
    st.builds(lambda h, p: f"udp/{h}:{p}", _hosts, st.integers(0, 65535)),
)


@given(st.lists(_endpoint, max_size=6), st.booleans())
def test_each_plain_tcp_endpoint_gets_one_udp_endpoint_on_its_address_and_nothing_else_changes(endpoints, connecting):
    out = links.paired(endpoints, connecting)
    plain = [e for e in endpoints if e.startswith("tcp/") and "?" not in e]
    assert len(out) == len(endpoints) + len(plain)
    others = [e for e in out if not (e.startswith(("udp/", "tcp/")) and e.split("/", 1)[1].split("?")[0]
                                     in {p.split("/", 1)[1] for p in plain})]
    assert others == [e for e in endpoints if e not in plain] or set(others) <= set(endpoints)
    for endpoint in plain:
        address = endpoint.split("/", 1)[1]
        if connecting:  # (the user's own tcp/...?rel=1 endpoints may come before the pair)
            pair = [f"udp/{address}?rel=0", f"tcp/{address}?rel=1"]
            assert any(out[i:i + 2] == pair for i in range(len(out) - 1)), "UDP first, beside its TCP link"
        else:
            assert any(out[i:i + 2] == [endpoint, f"udp/{address}"] for i in range(len(out) - 1))
    assert links.paired(endpoints, connecting) == out
    assert links.pairable(endpoints) == bool(plain)


def test_off_by_default_the_sessions_are_as_before():
    loaded = compose.load(ROBOT, ["run.name=blue-2", "robots.blue.robots=[2]"])
    hub, node = compose.hub_session(loaded), compose.node_session(loaded)
    assert (hub.listen, hub.connect, node.best_effort) == (["tcp/127.0.0.1:7447"], ["tcp/10.77.0.1:7447"], [])
    assert links.zenoh_options(hub.listen + hub.connect, node.best_effort) == {}


def test_on_a_robot_hub_pairs_its_links_and_its_roles_publish_the_realtime_keys_best_effort():
    loaded = compose.load(ROBOT, ["run.name=blue-2", "robots.blue.robots=[2]", "zenoh.best_effort_udp=true",
                                  'zenoh.connect=["tcp/127.0.0.1:17447"]'])
    hub, node = compose.hub_session(loaded), compose.node_session(loaded)
    assert hub.listen == ["tcp/127.0.0.1:7447", "udp/127.0.0.1:7447"]
    assert hub.connect == ["udp/127.0.0.1:17447?rel=0", "tcp/127.0.0.1:17447?rel=1"]
    assert node.connect == ["tcp/127.0.0.1:7447"], "the roles reach their own hub over loopback TCP"
    assert node.best_effort == list(links.BEST_EFFORT_KEYS)
    assert from_env(SessionConfig(), to_env(node)) == node, "what the manager hands its children"
    options = links.zenoh_options(hub.listen + hub.connect, [])
    assert options["transport/unicast/max_links"] == 2


@pytest.mark.parametrize("settings, says", [
    (['run.mode="lockstep"'], 'needs run.mode = "realtime"'),
    (['zenoh.connect=["udp/10.77.0.1:7447"]', 'zenoh.listen=["tls/127.0.0.1:7447"]'], "needs a plain tcp/ endpoint"),
])
def test_a_launch_refuses_it_where_it_cannot_be_safe_in_one_line_with_exit_2(tmp_path, settings, says):
    sets = [x for s in ["zenoh.best_effort_udp=true", *settings, f'run.folder="{tmp_path / "runs"}"'] for x in ("--set", s)]
    done = subprocess.run([sys.executable, "-m", "cross.cli", "launch", str(ROBOT), *sets],
                          env=child_env(), capture_output=True, text=True, timeout=60)
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and done.stderr.startswith(f"error: {ROBOT}: "), done.stderr
    assert says in done.stderr and "at `$.zenoh.best_effort_udp`" in done.stderr, done.stderr
    assert not (tmp_path / "runs").exists()


def test_tls_is_refused_with_it():
    with pytest.raises(compose.ComposeError, match="not encrypted"):
        compose.check(compose.Compose(zenoh=compose.Zenoh(best_effort_udp=True, tls=True, credentials="x"),
                                      run=compose.Run(mode="realtime")), ROBOT)


def _port_free_for_both() -> int:
    while True:
        with socket.socket() as tcp, socket.socket(type=socket.SOCK_DGRAM) as udp:
            tcp.bind(("127.0.0.1", 0))
            try:
                udp.bind(("127.0.0.1", tcp.getsockname()[1]))
            except OSError:
                continue
            return tcp.getsockname()[1]


def _relay(port: int, target: int, *flags: str) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, NETPROXY, "--listen", f"127.0.0.1:{port}", "--to", f"127.0.0.1:{target}",
                             "--seed", "7", *flags], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert json.loads(proc.stdout.readline()) == {"listening": f"127.0.0.1:{port}"}, proc.stderr.read()
    return proc


def _stopped(proc: subprocess.Popen) -> dict:
    proc.send_signal(signal.SIGTERM)
    out, _ = proc.communicate(timeout=20)
    return json.loads(out.strip().splitlines()[-1])


@pytest.mark.slow
def test_best_effort_keys_take_the_udp_link_and_reliable_ones_keep_tcp_between_two_hubs():
    """Two hubs joined through two relays: TCP slow (150 ms) and lossless, UDP fast and losing 20 %.
    What a best-effort key carries comes fast and not all of it; a reliable key all, and slow."""
    team_port, relay_port, robot_port = _port_free_for_both(), _port_free_for_both(), _port_free_for_both()
    tcp = _relay(relay_port, team_port, "--delay-ms", "150", "--loss", "0")
    udp = _relay(relay_port, team_port, "--delay-ms", "0", "--loss", "0.2", "--udp")
    arrived: dict[str, deque[float]] = {"be": deque(), "rel": deque()}
    try:
        team = SessionConfig(mode="router", listen=links.paired([f"tcp/127.0.0.1:{team_port}"], False), connect=[])
        robot = SessionConfig(mode="router", listen=[f"tcp/127.0.0.1:{robot_port}"],
                              connect=links.paired([f"tcp/127.0.0.1:{relay_port}"], True))
        sender = SessionConfig(mode="client", listen=[], connect=[f"tcp/127.0.0.1:{robot_port}"], best_effort=["links/be"])
        with open_session(team) as hub, open_session(robot) as robot_hub, open_session(sender) as client:
            # a UDP handshake lost on the way is retried (zenoh does not repeat its datagrams)
            def to_team() -> list[str]:
                # every link but the sender's (the UDP one goes through the hub's gate: cross.link_gate)
                return sorted(str(link.dst).split("/")[0] for link in robot_hub.info.links()
                              if f":{robot_port}" not in str(link.src))

            deadline = time.monotonic() + 30
            while time.monotonic() < deadline and to_team() != ["tcp", "udp"]:
                time.sleep(0.2)
            assert to_team() == ["tcp", "udp"], "one transport of two links to the team hub"
            subs = [hub.declare_subscriber(f"links/{k}", lambda s, k=k: arrived[k].append(
                time.time() - float(s.payload.to_string()))) for k in arrived]
            publishers = {k: client.declare_publisher(f"links/{k}") for k in arrived}
            time.sleep(1.0)  # the subscriptions known on the robot's side
            for _ in range(100):
                for publisher in publishers.values():
                    publisher.put(repr(time.time()))
                time.sleep(0.02)
            time.sleep(1.0)
            for sub in subs:
                sub.undeclare()
    finally:
        udp_stats, tcp_stats = _stopped(udp), _stopped(tcp)
    assert len(arrived["rel"]) == 100 and min(arrived["rel"]) >= 0.15, "reliable: everything, over the slow TCP"
    assert udp_stats["dropped"] > 0 and 30 <= len(arrived["be"]) < 100, "best effort: over the lossy UDP, not all"
    assert statistics.median(arrived["be"]) < 0.1, "best effort does not wait for TCP"
    assert tcp_stats["passed"] > 0


class _Links:
    """The robot hub's links to the team hub (through the relay's port), as its link events tell:
    (protocol, added) in order."""

    def __init__(self, session, relay_port: int) -> None:
        self.events: deque[tuple[str, bool]] = deque()
        self.relay_port = relay_port
        self._listener = session.info.declare_link_events_listener(self._on, history=True)

    def _on(self, event) -> None:
        protocol, _, _ = str(event.link.dst).partition("/")
        if protocol == "tcp" and f":{self.relay_port}" not in str(event.link.dst):
            return  # the sender's link to this hub (the UDP link's goes through the hub's gate)
        if protocol in ("tcp", "udp"):
            self.events.append((protocol, "PUT" in str(event.kind)))

    def up(self) -> set[str]:
        live: dict[str, int] = {"tcp": 0, "udp": 0}
        for protocol, added in list(self.events):
            live[protocol] += 1 if added else -1
        return {protocol for protocol, n in live.items() if n > 0}


def _until(predicate, timeout_s: float):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if value := predicate():
            return value
        time.sleep(0.05)
    return predicate()


@pytest.mark.slow
def test_a_cut_link_rejoins_on_tcp_first_and_its_udp_link_never_stands_alone():
    """A robot hub joined to the team hub through both relays; both relays are stopped (the link
    is cut) until the transport is gone, then the UDP relay alone comes back for 4 s: no UDP link
    may join while there is no TCP link (a transport opened on UDP sends its link-state and
    declarations over it, and when those are lost the hubs stay deaf to each other). Then the TCP
    relay comes back: TCP joins first, UDP beside it, and keys cross both ways again."""
    team_port, relay_port, robot_port = _port_free_for_both(), _port_free_for_both(), _port_free_for_both()
    both = [("--delay-ms", "20", "--loss", "0"), ("--delay-ms", "0", "--loss", "0", "--udp")]
    relays = [_relay(relay_port, team_port, *flags) for flags in both]
    team = SessionConfig(mode="router", listen=links.paired([f"tcp/127.0.0.1:{team_port}"], False), connect=[])
    robot = SessionConfig(mode="router", listen=[f"tcp/127.0.0.1:{robot_port}"],
                          connect=links.paired([f"tcp/127.0.0.1:{relay_port}"], True))
    near = SessionConfig(mode="client", listen=[], connect=[f"tcp/127.0.0.1:{robot_port}"], best_effort=["links/be/*"])
    heard: dict[str, deque[float]] = {f"{k}/{way}": deque() for k in ("be", "rel") for way in ("out", "in")}
    try:
        with open_session(team) as hub, open_session(robot) as robot_hub, open_session(near) as client:
            seen = _Links(robot_hub, relay_port)
            for session, way in ((hub, "out"), (client, "in")):
                for kind in ("be", "rel"):
                    session.declare_subscriber(f"links/{kind}/{way}", lambda s, k=f"{kind}/{way}": heard[k].append(time.monotonic()))

            def crossing(since: float) -> bool:
                for kind in ("be", "rel"):
                    client.put(f"links/{kind}/out", b"x")
                    hub.put(f"links/{kind}/in", b"x")
                return all(q and q[-1] > since for q in heard.values())

            assert _until(lambda: seen.up() == {"tcp", "udp"}, 30), list(seen.events)
            assert _until(lambda: crossing(0.0), 10), "keys cross both ways before the cut"
            for relay in relays:
                _stopped(relay)
            assert _until(lambda: not seen.up(), 15), list(seen.events)
            relays[1] = _relay(relay_port, team_port, *both[1])
            cut_events = len(seen.events)
            time.sleep(4.0)  # four UDP handshakes or so, each through a lossless relay
            assert list(seen.events)[cut_events:] == [], "a UDP link joined without a TCP link"
            relays[0] = _relay(relay_port, team_port, *both[0])
            assert _until(lambda: seen.up() == {"tcp", "udp"}, 30), list(seen.events)
            assert list(seen.events)[cut_events] == ("tcp", True), "the transport reopens on TCP"
            back = time.monotonic()
            assert _until(lambda: crossing(back), 10), {k: len(q) for k, q in heard.items()}
    finally:
        for relay in relays:
            if relay.poll() is None:
                _stopped(relay)


def test_the_gate_relays_both_ways_one_upstream_socket_per_link_and_admits_new_links_only_when_told():
    with socket.socket(type=socket.SOCK_DGRAM) as team, socket.socket(type=socket.SOCK_DGRAM) as a, \
            socket.socket(type=socket.SOCK_DGRAM) as b, socket.socket(type=socket.SOCK_DGRAM) as c:
        team.bind(("127.0.0.1", 0))
        for s in (team, a, b, c):
            s.settimeout(2.0)
        gate = link_gate.UdpGate("127.0.0.1:{}".format(team.getsockname()[1]))
        try:
            gate.admits = True
            a.sendto(b"from a", ("127.0.0.1", gate.port))
            data, upstream_a = team.recvfrom(100)
            assert data == b"from a"
            team.sendto(b"to a", upstream_a)
            assert a.recvfrom(100)[0] == b"to a", "the team hub's answer reaches the link it answers"
            b.sendto(b"from b", ("127.0.0.1", gate.port))
            data, upstream_b = team.recvfrom(100)
            assert data == b"from b" and upstream_b != upstream_a, "each link its own upstream socket"
            gate.admits = False
            a.sendto(b"a again", ("127.0.0.1", gate.port))
            assert team.recvfrom(100) == (b"a again", upstream_a), "a link already started keeps passing"
            team.sendto(b"to a again", upstream_a)
            assert a.recvfrom(100)[0] == b"to a again"
            c.sendto(b"from c", ("127.0.0.1", gate.port))
            team.settimeout(0.5)
            with pytest.raises(TimeoutError):
                team.recvfrom(100)
            assert gate.dropped == 1 and gate.passed == 5
        finally:
            gate.close()


def test_only_a_udp_endpoint_paired_with_a_tcp_one_is_gated():
    gates = link_gate.Gates(["udp/127.0.0.1:7447?rel=0", "tcp/127.0.0.1:7447?rel=1", "udp/127.0.0.1:7448?rel=0",
                             "tcp/127.0.0.1:7449"])
    try:
        assert gates.endpoints[1:] == ["tcp/127.0.0.1:7447?rel=1", "udp/127.0.0.1:7448?rel=0", "tcp/127.0.0.1:7449"]
        gate = gates.gates["127.0.0.1:7447"]
        assert gates.endpoints[0] == f"udp/127.0.0.1:{gate.port}?rel=0" and len(set(gates.gates.values())) == 1
    finally:
        gates.close()


def test_only_a_udp_listen_endpoint_paired_with_a_tcp_one_gets_a_relay_and_zenoh_listens_behind_it():
    paired, alone = _port_free_for_both(), _port_free_for_both()
    gates = link_gate.Gates([], [f"tcp/127.0.0.1:{paired}", f"udp/127.0.0.1:{paired}", f"udp/127.0.0.1:{alone}"])
    try:
        (relay,) = gates.relays
        assert gates.listen == [f"tcp/127.0.0.1:{paired}", f"udp/127.0.0.1:{relay.port}", f"udp/127.0.0.1:{alone}"]
        assert relay.port != paired
    finally:
        gates.close()


def test_a_relay_that_cannot_listen_says_where_in_one_line():
    with socket.socket(type=socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 0))
        address = "127.0.0.1:{}".format(taken.getsockname()[1])
        with pytest.raises(ConfigError, match=f"^udp/{address}: cannot listen there: ") as refused:
            link_gate.Gates([], [f"tcp/{address}", f"udp/{address}"])
    assert "\n" not in str(refused.value)


# zenoh transport messages as the gate tells them apart: by their first byte (cross.link_flow)
INIT_SYN, INIT_ACK, OPEN_SYN, OPEN_ACK, CLOSE, FRAME = b"\x01syn", b"\x21ack", b"\x02syn", b"\x22ack", b"\x03\x00", b"\x05data"


def _received(sock: socket.socket, timeout_s: float) -> list[tuple[bytes, tuple]]:
    """Every datagram ``sock`` gets within ``timeout_s``."""
    out, deadline = [], time.monotonic() + timeout_s
    while True:
        sock.settimeout(max(deadline - time.monotonic(), 0.001))
        try:
            out.append(sock.recvfrom(100))
        except TimeoutError:
            return out


@pytest.fixture
def gate_and_ends():
    """A gate to a fake team hub (``team``) and a fake local link (``link``), both UDP sockets."""
    with socket.socket(type=socket.SOCK_DGRAM) as team, socket.socket(type=socket.SOCK_DGRAM) as link:
        team.bind(("127.0.0.1", 0))
        gate = link_gate.UdpGate("127.0.0.1:{}".format(team.getsockname()[1]))
        try:
            yield gate, team, link
        finally:
            gate.close()


@pytest.mark.parametrize("datagram, kind", [(INIT_SYN, "init-syn"), (INIT_ACK, "init-ack"), (OPEN_SYN, "open-syn"),
                                            (OPEN_ACK, "open-ack"), (CLOSE, "close"), (FRAME, "frame"), (b"", "empty")])
def test_the_gate_tells_a_datagram_by_the_zenoh_message_it_starts_with(datagram, kind):
    assert link_flow.kind_of(datagram) == kind


def test_an_unanswered_init_syn_is_sent_again_from_a_new_socket_and_the_first_answer_carries_the_link(gate_and_ends):
    gate, team, link = gate_and_ends
    gate.admits = True
    link.sendto(INIT_SYN, ("127.0.0.1", gate.port))
    first = _received(team, link_flow.RESEND_S * 0.8)
    again = _received(team, link_flow.RESEND_S * 1.5)
    assert [d for d, _ in first] == [INIT_SYN] and again and again[0][0] == INIT_SYN, (first, again)
    assert again[0][1] != first[0][1], "sent again from another address: a new handshake at the team hub"
    team.sendto(INIT_ACK, again[0][1])  # the second socket's answer comes first
    team.sendto(INIT_ACK, first[0][1])  # the first one's, late
    assert [d for d, _ in _received(link, 0.3)] == [INIT_ACK], "one answer down, the first"
    _received(team, 0.01)
    link.sendto(OPEN_SYN, ("127.0.0.1", gate.port))
    opens = _received(team, link_flow.RESEND_S * 1.5)
    assert [d for d, _ in opens] == [OPEN_SYN, OPEN_SYN], opens
    assert {a for _, a in opens} == {again[0][1]}, "the open-syn goes where the init-ack came from, again there"
    team.sendto(OPEN_ACK, again[0][1])
    assert [d for d, _ in _received(link, 0.3)] == [OPEN_ACK]
    team.sendto(FRAME, again[0][1])
    assert [d for d, _ in _received(link, 0.3)] == [FRAME]
    assert all(d != OPEN_SYN for d, _ in _received(team, link_flow.RESEND_S * 2)), "nothing sent again once answered"


def test_an_init_syn_is_never_sent_again_more_than_twice(gate_and_ends):
    gate, team, link = gate_and_ends
    gate.admits = True
    link.sendto(INIT_SYN, ("127.0.0.1", gate.port))
    sent = _received(team, link_flow.RESEND_S * (link_flow.RESENDS + 2))
    assert [d for d, _ in sent] == [INIT_SYN] * (1 + link_flow.RESENDS)
    assert len({a for _, a in sent}) == 1 + link_flow.RESENDS


def test_an_init_syn_no_tcp_link_let_pass_is_held_and_sent_when_one_is_up_and_a_stale_one_told_to_close(gate_and_ends):
    gate, team, link = gate_and_ends
    link.sendto(INIT_SYN, ("127.0.0.1", gate.port))
    assert _received(team, link_gate._HOLD_S / 2) == [], "nothing reaches the team hub while no TCP link is up"
    gate.admits = True
    assert [d for d, _ in _received(team, 0.15)] == [INIT_SYN], "released when the TCP link is up"
    gate.admits = False
    with socket.socket(type=socket.SOCK_DGRAM) as later:
        later.sendto(INIT_SYN, ("127.0.0.1", gate.port))
        time.sleep(link_gate._HOLD_S + 0.2)  # zenoh gives a handshake one second: an answer now might come too late
        _received(team, 0.01)
        gate.admits = True
        assert _received(team, 0.3) == [], "a stale init-syn is not sent"
        assert [d for d, _ in _received(later, 0.3)] == [CLOSE], "its link is told to close (zenoh then tries anew)"
        later.sendto(CLOSE, ("127.0.0.1", gate.port))  # zenoh closes it, saying so
        assert _received(team, 0.3) == [], "a link the gate never let through closes without a word upstream"


def _opened(gate, team, link) -> tuple:
    """A link's handshake through the gate, answered by the fake team hub; its upstream address."""
    gate.admits = True
    link.sendto(INIT_SYN, ("127.0.0.1", gate.port))
    _, upstream = team.recvfrom(100)
    team.sendto(INIT_ACK, upstream)
    assert link.recvfrom(100)[0] == INIT_ACK
    link.sendto(OPEN_SYN, ("127.0.0.1", gate.port))
    assert team.recvfrom(100)[0] == OPEN_SYN
    return upstream


def test_what_the_team_hub_sends_before_a_lost_open_ack_is_kept_from_zenoh_and_the_open_syn_sent_again(gate_and_ends):
    gate, team, link = gate_and_ends
    upstream = _opened(gate, team, link)
    team.sendto(FRAME, upstream)  # the team hub took the link for open: its open-ack was lost
    assert _received(link, 0.1) == [], "zenoh would fail the link on a frame before its open-ack"
    assert [d for d, _ in _received(team, link_flow.RESEND_S * 1.5)] == [OPEN_SYN], "the open-syn sent again"
    team.sendto(OPEN_ACK, upstream)  # the team hub's side sends its open-ack again (cross.link_listen)
    team.sendto(FRAME, upstream)
    assert [d for d, _ in _received(link, 0.3)] == [OPEN_ACK, FRAME], "the link opens, and carries the frames"


def test_once_the_last_open_syn_sent_again_is_unanswered_too_the_frames_go_down_and_zenoh_fails_the_try(gate_and_ends):
    gate, team, link = gate_and_ends
    upstream = _opened(gate, team, link)
    deadline = time.monotonic() + link_flow.RESEND_S * (link_flow.RESENDS + 0.5)
    while time.monotonic() < deadline:
        team.sendto(FRAME, upstream)  # the team hub sends every tick; every open-ack lost
        time.sleep(0.05)
    assert _received(link, 0.05) == [], "held back while an open-syn sent again may still be answered"
    assert [d for d, _ in _received(team, 0.05)] == [OPEN_SYN] * link_flow.RESENDS
    time.sleep(link_flow.RESEND_S)  # the last open-syn sent again is unanswered after RESEND_S
    team.sendto(FRAME, upstream)
    assert [d for d, _ in _received(link, 0.2)] == [FRAME], "then down: zenoh fails the try at once"


def test_a_close_lost_on_the_way_is_sent_again_while_the_team_hub_still_sends_on_the_link(gate_and_ends):
    gate, team, link = gate_and_ends
    upstream = _opened(gate, team, link)
    team.sendto(OPEN_ACK, upstream)
    team.sendto(FRAME, upstream)
    assert [d for d, _ in _received(link, 0.3)] == [OPEN_ACK, FRAME]
    link.sendto(CLOSE, ("127.0.0.1", gate.port))  # zenoh closes the link
    assert team.recvfrom(100)[0] == CLOSE
    _received(team, 0.1)
    team.sendto(FRAME, upstream)  # that Close was lost
    assert [d for d, _ in _received(team, 0.2)] == [CLOSE], "sent again"
    assert _received(link, 0.1) == [], "nothing more goes down a closed link"
    team.sendto(CLOSE, upstream)
    assert _received(team, 0.2) == [], "never a Close for a Close"
    time.sleep(link_flow.CLOSE_REPEAT_S)
    team.sendto(FRAME, upstream)
    team.sendto(FRAME, upstream)
    assert [d for d, _ in _received(team, 0.2)] == [CLOSE], "at most one per CLOSE_REPEAT_S"


class _ScriptedUdpRelay:
    """A UDP relay on ``port`` to ``target`` (one upstream socket per client) that drops, once
    each, the datagrams named in ``drops`` (``("up" or "down", kind)``, cross.link_flow's kinds)."""

    def __init__(self, port: int, target: int, drops: list[tuple[str, str]]) -> None:
        self.drops, self.dropped = list(drops), []
        self._target = ("127.0.0.1", target)
        self._listen = socket.socket(type=socket.SOCK_DGRAM)
        self._listen.bind(("127.0.0.1", port))
        self._up: dict[tuple, socket.socket] = {}
        self._selector = selectors.DefaultSelector()
        self._selector.register(self._listen, selectors.EVENT_READ)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _passes(self, way: str, data: bytes) -> bool:
        if (way, kind := link_flow.kind_of(data)) in self.drops:
            self.drops.remove((way, kind))
            self.dropped.append((way, kind))
            return False
        return True

    def _run(self) -> None:
        while not self._stop.is_set():
            for key, _ in self._selector.select(0.05):
                data, sender = key.fileobj.recvfrom(65536)
                if key.fileobj is self._listen:
                    if sender not in self._up:
                        self._up[sender] = socket.socket(type=socket.SOCK_DGRAM)
                        self._up[sender].connect(self._target)
                        self._selector.register(self._up[sender], selectors.EVENT_READ, sender)
                    if self._passes("up", data):
                        self._up[sender].send(data)
                elif self._passes("down", data):
                    self._listen.sendto(data, key.data)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)
        for sock in [self._listen, *self._up.values()]:
            sock.close()


class _Timed:
    """A session's link events to one protocol, timed: (monotonic time, added)."""

    def __init__(self, session, protocol: str, not_port: int | None = None) -> None:
        self.events: deque[tuple[float, bool]] = deque()
        self._protocol, self._not_port = protocol, not_port
        self._listener = session.info.declare_link_events_listener(self._on, history=True)

    def _on(self, event) -> None:
        if str(event.link.dst).startswith(f"{self._protocol}/") and not (
                self._not_port and f":{self._not_port}" in str(event.link.src) + str(event.link.dst)):
            self.events.append((time.monotonic(), "PUT" in str(event.kind)))


def _hubs_through(relay_port: int, team_port: int, robot_port: int):
    """The team hub's and a robot hub's configs, the robot's links through ``relay_port``."""
    team = SessionConfig(mode="router", listen=links.paired([f"tcp/127.0.0.1:{team_port}"], False), connect=[])
    robot = SessionConfig(mode="router", listen=[f"tcp/127.0.0.1:{robot_port}"],
                          connect=links.paired([f"tcp/127.0.0.1:{relay_port}"], True))
    return team, robot


@pytest.mark.slow
def test_a_udp_handshake_whose_init_syn_and_open_syn_are_lost_still_opens_on_its_first_try():
    """The robot hub's UDP link through a relay that loses its first init-syn and its first
    open-syn: each is sent again by the gate, and the link opens within a second of the TCP link
    (zenoh alone would fail two tries of a second each, and wait between them)."""
    team_port, relay_port, robot_port = _port_free_for_both(), _port_free_for_both(), _port_free_for_both()
    tcp = _relay(relay_port, team_port, "--delay-ms", "0", "--loss", "0")
    udp = _ScriptedUdpRelay(relay_port, team_port, [("up", "init-syn"), ("up", "open-syn")])
    team, robot = _hubs_through(relay_port, team_port, robot_port)
    try:
        with open_session(team), open_session(robot) as robot_hub:
            seen = {p: _Timed(robot_hub, p, not_port=robot_port) for p in ("tcp", "udp")}
            assert _until(lambda: seen["udp"].events, 15), "the UDP link never opened"
            tcp_up, udp_up = seen["tcp"].events[0][0], seen["udp"].events[0][0]
    finally:
        udp.close()
        _stopped(tcp)
    assert udp.dropped == [("up", "init-syn"), ("up", "open-syn")]
    assert udp_up - tcp_up < 1.0, f"the UDP link opened {udp_up - tcp_up:.2f} s after the TCP link"


@pytest.mark.slow
def test_a_udp_link_whose_every_open_ack_and_then_close_are_lost_is_closed_at_the_team_hub_soon():
    """The team hub's open-ack is lost, and so is each one sent again: the team hub takes the
    link for open and sends its best effort there, while the robot hub's zenoh gives the link up
    when its second runs out, without a word. When zenoh tries anew, the gate closes the old link
    at the team hub, and sends that Close again while the team hub still sends (the first is
    lost): the team hub lets the link go well before its lease (3 s here) would, and a UDP link
    opens beside the TCP one."""
    team_port, relay_port, robot_port = _port_free_for_both(), _port_free_for_both(), _port_free_for_both()
    tcp = _relay(relay_port, team_port, "--delay-ms", "0", "--loss", "0")
    lost = [("down", "open-ack")] * (1 + link_flow.RESENDS) + [("up", "close")]
    udp = _ScriptedUdpRelay(relay_port, team_port, lost)
    team, robot = _hubs_through(relay_port, team_port, robot_port)
    team, robot = (msgspec.structs.replace(cfg, lease_s=3.0) for cfg in (team, robot))
    near = SessionConfig(mode="client", listen=[], connect=[f"tcp/127.0.0.1:{robot_port}"])
    try:
        with open_session(team) as hub, open_session(robot) as robot_hub, open_session(near) as client:
            at_team = _Timed(hub, "udp")
            at_robot = _Timed(robot_hub, "udp", not_port=robot_port)
            client.declare_subscriber("links/clock", lambda s: None)
            clock = hub.declare_publisher("links/clock", reliability=zenoh.Reliability.BEST_EFFORT)
            deadline = time.monotonic() + 20
            while time.monotonic() < deadline and not at_robot.events:
                clock.put(b"tick")  # what the team hub sends every tick
                time.sleep(0.05)
            team_links = list(at_team.events)
    finally:
        udp.close()
        _stopped(tcp)
    assert udp.dropped == lost, udp.dropped
    assert at_robot.events, "no UDP link opened at the robot hub"
    assert [added for _, added in team_links[:3]] == [True, False, True], team_links
    held_s = team_links[1][0] - team_links[0][0]
    assert held_s < 2.2, f"the team hub kept the link the robot hub had given up {held_s:.2f} s"


@pytest.mark.parametrize("up_in_zenoh", [False, True])
def test_a_link_zenoh_gave_up_on_after_its_open_syn_is_closed_at_the_team_hub_when_zenoh_tries_anew(
        gate_and_ends, up_in_zenoh):
    """zenoh drops a link whose second ran out without a word; the team hub may have taken it
    for open (its open-ack late): the gate closes it there when zenoh tries a new link. A link
    zenoh has up (its link events say) is left alone."""
    gate, team, link = gate_and_ends
    gate.admits = True
    link.sendto(INIT_SYN, ("127.0.0.1", gate.port))
    _, upstream = team.recvfrom(100)
    team.sendto(INIT_ACK, upstream)
    assert link.recvfrom(100)[0] == INIT_ACK
    link.sendto(OPEN_SYN, ("127.0.0.1", gate.port))
    team.recvfrom(100)
    team.sendto(OPEN_ACK, upstream)  # too late, or not: zenoh's link events tell
    assert link.recvfrom(100)[0] == OPEN_ACK
    if up_in_zenoh:
        gate.up.add(link.getsockname()[1])
    _received(team, 0.05)
    with socket.socket(type=socket.SOCK_DGRAM) as anew:
        anew.sendto(INIT_SYN, ("127.0.0.1", gate.port))
        got = _received(team, 0.1)
        assert (INIT_SYN, upstream) not in got and [d for d, _ in got].count(INIT_SYN) == 1, got
        if up_in_zenoh:
            assert CLOSE not in [d for d, _ in got], got
            return
        assert [(d, a) for d, a in got if d == CLOSE] == [(CLOSE, upstream)], got
        team.sendto(FRAME, upstream)  # the team hub did not hear it
        assert [d for d, _ in _received(team, 0.1)].count(CLOSE) == 1, "sent again while it still sends"


@pytest.mark.slow
def test_a_udp_handshake_whose_open_ack_is_lost_opens_on_its_first_try():
    """The team hub's first open-ack is lost on the way while it sends best effort every tick:
    the team hub takes the link for open at once and sends frames on it. The robot hub's gate
    keeps those frames from zenoh (which would fail the link on the first) and sends the open-syn
    again; the team hub's side sends its open-ack again (cross.link_listen): the first try
    opens, within a second of the TCP link, and the team hub never holds a UDP link it lets go."""
    team_port, relay_port, robot_port = _port_free_for_both(), _port_free_for_both(), _port_free_for_both()
    tcp = _relay(relay_port, team_port, "--delay-ms", "0", "--loss", "0")
    udp = _ScriptedUdpRelay(relay_port, team_port, [("down", "open-ack")])
    team, robot = _hubs_through(relay_port, team_port, robot_port)
    near = SessionConfig(mode="client", listen=[], connect=[f"tcp/127.0.0.1:{robot_port}"])
    try:
        with open_session(team) as hub, open_session(robot) as robot_hub, open_session(near) as client:
            at_team = _Timed(hub, "udp")
            seen = {p: _Timed(robot_hub, p, not_port=robot_port) for p in ("tcp", "udp")}
            client.declare_subscriber("links/clock", lambda s: None)
            clock = hub.declare_publisher("links/clock", reliability=zenoh.Reliability.BEST_EFFORT)
            deadline = time.monotonic() + 15
            while time.monotonic() < deadline and not seen["udp"].events:
                clock.put(b"tick")  # what the team hub sends every tick
                time.sleep(0.05)
            for _ in range(10):
                clock.put(b"tick")  # a link that opened stays open while the team hub sends on it
                time.sleep(0.05)
            team_links = [added for _, added in at_team.events]
            robot_links = [added for _, added in seen["udp"].events]
            tcp_up = seen["tcp"].events[0][0] if seen["tcp"].events else math.inf
            udp_up = seen["udp"].events[0][0] if seen["udp"].events else math.inf
    finally:
        udp.close()
        _stopped(tcp)
    assert udp.dropped == [("down", "open-ack")], udp.dropped
    assert robot_links == [True], f"the robot hub's UDP links: {robot_links}"
    assert team_links == [True], f"the team hub's UDP links (added or not): {team_links}"
    assert udp_up - tcp_up < 1.0, f"the UDP link opened {udp_up - tcp_up:.2f} s after the TCP link"


@pytest.fixture
def relay_and_ends():
    """A listening relay in front of a fake zenoh listener (``zenoh``), and two fake peers."""
    port = _port_free_for_both()
    relay = link_listen.ListenRelay(f"127.0.0.1:{port}")
    with socket.socket(type=socket.SOCK_DGRAM) as zenoh_end, socket.socket(type=socket.SOCK_DGRAM) as a, \
            socket.socket(type=socket.SOCK_DGRAM) as b:
        zenoh_end.bind(("127.0.0.1", relay.port))
        try:
            yield relay, ("127.0.0.1", port), zenoh_end, a, b
        finally:
            relay.close()


def test_the_relay_passes_each_peer_both_ways_from_its_own_loopback_socket(relay_and_ends):
    relay, public, zenoh_end, a, b = relay_and_ends
    a.sendto(INIT_SYN, public)
    data, from_a = zenoh_end.recvfrom(100)
    b.sendto(INIT_SYN, public)
    _, from_b = zenoh_end.recvfrom(100)
    assert data == INIT_SYN and from_a[0] == "127.0.0.1" and from_a != from_b, "each peer a link of its own"
    zenoh_end.sendto(INIT_ACK, from_b)
    assert b.recvfrom(100) == (INIT_ACK, public), "zenoh's answer goes to its peer, from the public port"
    assert _received(a, 0.1) == []


def test_the_relay_answers_an_open_syn_that_comes_again_with_zenohs_open_ack_until_the_peer_speaks_on_its_link(
        relay_and_ends):
    relay, public, zenoh_end, a, b = relay_and_ends
    a.sendto(INIT_SYN, public)
    _, from_a = zenoh_end.recvfrom(100)
    a.sendto(OPEN_SYN, public)
    assert zenoh_end.recvfrom(100)[0] == OPEN_SYN
    zenoh_end.sendto(OPEN_ACK, from_a)
    assert a.recvfrom(100)[0] == OPEN_ACK
    for _ in range(link_flow.RESENDS + 1):
        a.sendto(OPEN_SYN, public)  # the open-ack was lost on the way: the peer's gate sends it again
    assert [d for d, _ in _received(a, 0.3)] == [OPEN_ACK] * link_flow.RESENDS, "sent again, at most RESENDS times"
    assert _received(zenoh_end, 0.1) == [], "zenoh ignores a second open-syn: not passed on"
    assert relay.replayed == link_flow.RESENDS
    b.sendto(b"\x02other", public)
    assert _received(b, 0.1) == [], "no other peer's open-syn is answered for it"
    a.sendto(FRAME, public)  # the peer speaks on its link: it has the open-ack
    a.sendto(OPEN_SYN, public)
    assert [d for d, _ in _received(zenoh_end, 0.2)] == [b"\x02other", FRAME, OPEN_SYN]
    assert _received(a, 0.1) == []
