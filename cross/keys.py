"""The key-expression contract (docs/design.md §3) as functions, so no key is spelled by hand.

- data: ``cross/<team>/<robot>/<role>/<topic>``, named by the publisher's own role;
- simulator: ``cross/sim/clock``, ``cross/sim/<team>/<robot>/<sensor>``, ``cross/sim/referee``,
  ``cross/sim/truth``;
- liveliness: ``@cross/lv/<team>/<robot>/<role>``, ``@cross/lv/sim/bridge``,
  ``@cross/lv/manager/<name>``;
- manager status: the queryable ``cross/manager/<name>/status``.

Every chunk matches ``[a-z0-9_-]+``; teams are names, robots are numbers. The team names ``sim``
and ``manager`` are reserved, because their keys would be read as simulator or manager keys.
Subscribers that listen to many robots or roles use the ``*_pattern`` functions, where a chunk
may also be the wildcard :data:`ANY`; the ``*_key`` functions name one key and refuse it.
"""

from __future__ import annotations

import re

_CHUNK = re.compile(r"[a-z0-9_-]+")
_RESERVED_TEAMS = frozenset({"sim", "manager"})

SIM_CLOCK = "cross/sim/clock"
SIM_REFEREE = "cross/sim/referee"
SIM_TRUTH = "cross/sim/truth"
SIM_VIEW = "cross/sim/view"  # the view stream: a rate-limited snapshot for cross view (cross/view/stream.py)
SIM_LIVELINESS = "@cross/lv/sim/bridge"
SIM_HEARTBEAT = "cross/sim/bridge/heartbeat"
"""The simulator bridge's heartbeat (it owns :data:`SIM_LIVELINESS`)."""
HEARTBEATS = "cross/*/*/*/heartbeat"
"""Every node's heartbeat (one key expression for supervisors and viewers)."""
LIVELINESS = "@cross/lv/**"
"""Every liveliness token of the system."""
ROLE_LIVELINESS = "@cross/lv/*/*/*"
"""Every role's liveliness token (:func:`liveliness_key`)."""
ANY = "*"
"""The wildcard chunk of the ``*_pattern`` functions: any one chunk."""


class KeyChunkError(ValueError):
    """A value that cannot be a chunk of a key expression."""


def chunk(value: str | int, what: str) -> str:
    """``value`` as a key chunk; raises :class:`KeyChunkError` naming ``what`` if it is not one."""
    text = str(value)
    if not _CHUNK.fullmatch(text):
        raise KeyChunkError(f"{what} {text!r} is not a key chunk: expected [a-z0-9_-]+")
    return text


def team_chunk(team: str) -> str:
    """A team name as a key chunk (not a reserved name)."""
    text = chunk(team, "team")
    if text in _RESERVED_TEAMS:
        raise KeyChunkError(f"team {text!r} is reserved: choose another team name")
    return text


def robot_chunk(robot: int | str) -> str:
    """A robot number as a key chunk."""
    text = chunk(robot, "robot")
    if not text.isdigit():
        raise KeyChunkError(f"robot {text!r} is not a robot number: expected digits")
    return text


def data_key(team: str, robot: int | str, role: str, topic: str) -> str:
    """``cross/<team>/<robot>/<role>/<topic>``."""
    return (
        f"cross/{team_chunk(team)}/{robot_chunk(robot)}/{chunk(role, 'role')}/{chunk(topic, 'topic')}"
    )


def data_pattern(team: str = ANY, robot: int | str = ANY, role: str = ANY, topic: str = ANY) -> str:
    """``cross/<team>/<robot>/<role>/<topic>`` to subscribe to, any chunk of which may be :data:`ANY`:
    ``data_pattern(role="control", topic="command")`` is ``cross/*/*/control/command``."""
    return "/".join(("cross", _or_any(team, team_chunk), _or_any(robot, robot_chunk),
                     _or_any(role, lambda r: chunk(r, "role")), _or_any(topic, lambda t: chunk(t, "topic"))))


def sim_pattern(team: str = ANY, robot: int | str = ANY, sensor: str = ANY) -> str:
    """``cross/sim/<team>/<robot>/<sensor>`` to subscribe to, any chunk of which may be :data:`ANY`:
    ``sim_pattern(sensor="camera")`` is ``cross/sim/*/*/camera``."""
    return "/".join(("cross", "sim", _or_any(team, team_chunk), _or_any(robot, robot_chunk),
                     _or_any(sensor, lambda s: chunk(s, "sensor"))))


def _or_any(value: str | int, check) -> str:
    return ANY if value == ANY else check(value)


def heartbeat_key(team: str, robot: int | str, role: str) -> str:
    """``cross/<team>/<robot>/<role>/heartbeat``: where a node shell publishes its heartbeat."""
    return data_key(team, robot, role, "heartbeat")


def sim_key(team: str, robot: int | str, sensor: str) -> str:
    """``cross/sim/<team>/<robot>/<sensor>``: a simulated sensor of one robot."""
    return f"cross/sim/{team_chunk(team)}/{robot_chunk(robot)}/{chunk(sensor, 'sensor')}"


def is_sim_key(key: str) -> bool:
    """Whether ``key`` (or a key expression) is under ``cross/sim/``: only the simulator may
    publish there (:mod:`cross.security`)."""
    return key.startswith("cross/sim/")


def liveliness_key(team: str, robot: int | str, role: str) -> str:
    """``@cross/lv/<team>/<robot>/<role>``: the liveliness token of a role."""
    return f"@cross/lv/{team_chunk(team)}/{robot_chunk(robot)}/{chunk(role, 'role')}"


def manager_liveliness_key(name: str) -> str:
    """``@cross/lv/manager/<name>``: the liveliness token of a manager."""
    return f"@cross/lv/manager/{chunk(name, 'manager name')}"


def manager_status_key(name: str) -> str:
    """``cross/manager/<name>/status``: the status queryable of a manager (``*`` for all)."""
    return f"cross/manager/{name if name == '*' else chunk(name, 'manager name')}/status"
