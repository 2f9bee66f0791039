"""Links that may lose packets (compose ``zenoh.best_effort_udp``): a UDP link beside each TCP one.

Over TCP a lost segment stalls everything behind it for a retransmission timeout, backing off as
losses follow each other (seconds at 20 % loss). With ``best_effort_udp`` a hub's every ``tcp/``
endpoint is paired with a ``udp/`` one on the same address and port, and both join one zenoh
transport (multilink, ``transport/unicast/max_links`` 2): reliable traffic (lockstep, declarations,
liveliness, status) keeps the TCP link, best-effort traffic takes the UDP link, where a lost
datagram is a lost message and nothing waits for it. What is best effort is named here, by key:
the realtime sensors, the simulator's clock and referee (each published every tick), the commands
to the simulator and the team channel, where the newest value is worth more than an old one
repaired.

Each link's handshake is given one second (zenoh waits ten by default): a handshake datagram lost
behind a lossy radio is retried soon. A hub's UDP link reaches the team hub through a gate
(:mod:`cross.link_gate`) that lets a new UDP link start only while its TCP link is up, so the
transport always opens on TCP: zenoh sends reliable messages over the UDP link when it is the
only one, and a lost link-state or declaration leaves the two hubs deaf to each other. The gate
also sends again what it can of a UDP handshake lost on the radio (:mod:`cross.link_flow`),
and the listening hub's UDP port is a relay that sends a lost open-ack again
(:mod:`cross.link_listen`): zenoh sends each of its datagrams once, and until one gets through
the best-effort traffic rides the lossy TCP link.
"""

from __future__ import annotations

from cross import keys

BEST_EFFORT_KEYS = (
    keys.sim_pattern(),  # cross/sim/<team>/<robot>/<sensor>
    keys.SIM_CLOCK,
    keys.SIM_REFEREE,  # sent every tick: the next one carries the same state
    keys.data_pattern(role="control", topic="command"),
    keys.data_pattern(role="vision", topic="head"),
    keys.data_pattern(role="communication", topic="team"),
)
"""What a realtime launch with ``best_effort_udp`` publishes best effort."""

_MAX_LINKS = 2  # one TCP, one UDP
_OPEN_TIMEOUT_MS = 1000


def _address(endpoint: str) -> str | None:
    """The ``host:port`` of a plain ``tcp/`` endpoint (no metadata), else None."""
    protocol, sep, address = endpoint.partition("/")
    if protocol != "tcp" or not sep or "?" in address or "#" in address:
        return None
    return address


def pairable(endpoints: list[str]) -> bool:
    """Whether one of ``endpoints`` is a plain ``tcp/`` endpoint a UDP link can be paired with."""
    return any(_address(e) is not None for e in endpoints)


def paired(endpoints: list[str], connecting: bool) -> list[str]:
    """``endpoints`` with a ``udp/`` endpoint beside each plain ``tcp/`` one. Connecting, the UDP
    link is named first and each link says its reliability (zenoh tells a transport's links
    apart by it); listening, the endpoints stay plain."""
    out: list[str] = []
    for endpoint in endpoints:
        address = _address(endpoint)
        if address is None:
            out.append(endpoint)
        elif connecting:
            out += [f"udp/{address}?rel=0", f"tcp/{address}?rel=1"]
        else:
            out += [endpoint, f"udp/{address}"]
    return out


def zenoh_options(endpoints: list[str], best_effort: list[str]) -> dict[str, object]:
    """The zenoh settings (json5 path to value) of a session on ``endpoints`` (listened on and
    connected to) that publishes the keys ``best_effort`` best effort; empty for neither."""
    options: dict[str, object] = {}
    if any(e.startswith("udp/") for e in endpoints):
        options["transport/unicast/max_links"] = _MAX_LINKS
        options["transport/unicast/open_timeout"] = _OPEN_TIMEOUT_MS
    if best_effort:
        options["qos/publication"] = [{"key_exprs": list(best_effort), "config": {"reliability": "best_effort"}}]
    return options
