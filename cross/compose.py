"""Compose files (contract): what a launch runs, as TOML validated by msgspec.

A compose file has a ``[zenoh]`` section (the hub, i.e. the manager's session, which every child
connects to), a ``[run]`` section (run folder, mode, restart policy), a top-level ``[params]``
table given to every process, generic ``[[process]]`` entries, and ``[[robots]]`` entries that
expand into one process per (robot, role) from a module template, or one per robot
(:mod:`cross.compose_processes`). Unknown keys, missing fields and bad values are refused with
one line naming the file and the field (:class:`ComposeError`).

``--set key=value`` overrides any field by dotted path before validation; see :func:`apply_set`.

A **secure** launch (``zenoh.credentials`` names a credentials folder, :mod:`cross.security`):
a hub manager admits only the users of the folder's ``users.txt`` and applies the team access
control; every child is a *client* (no direct peer links, which would bypass the hub's rules)
and presents its own credential: a role its team's, a ``[[process]]`` its ``user``'s. A manager in
``client`` mode joins another hub (``connect``, e.g. the team hub on the simulator host) as
``zenoh.user`` and its children join that hub too: the per-robot deployment.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal

import msgspec

from cross import links, security, tls
from cross.config import COMPACT_RUNTIME, HUB, LOOPBACK_ANY_PORT, NUMERIC_ENV, SessionConfig
# ComposeError, apply_set and toml_value are this module's interface too (re-exported).
from cross.compose_check import check, manager_user
from cross.overrides import ComposeError, apply_set, interpolate, toml_value  # noqa: F401

# Bounded above so that inf (TOML `inf`, or 1e400) and absurd waits are refused at load.
MAX_SECONDS = 1e6
PositiveSeconds = Annotated[float, msgspec.Meta(gt=0, le=MAX_SECONDS)]
Chunk = Annotated[str, msgspec.Meta(pattern=r"^[a-z0-9_-]+$")]


class Zenoh(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """The manager's session: a hub (router/peer) its children connect to on ``listen``, or a
    client of another hub (``connect``), which its children then join as well."""

    mode: Literal["peer", "router", "client"] = "router"
    listen: list[str] = msgspec.field(default_factory=lambda: [HUB])
    connect: list[str] = []  # other hubs, e.g. the other robots' managers
    multicast_scouting: bool = False
    lease_s: Annotated[float, msgspec.Meta(gt=0.1, le=60)] = 1.5
    node_listen: list[str] = msgspec.field(default_factory=lambda: [LOOPBACK_ANY_PORT])
    node_mode: Literal["peer", "client"] = "peer"  # client: children link only to this hub
    # compact: each child runs zenoh on one thread (cross.config.COMPACT_RUNTIME); zenoh: its
    # own defaults. A ZENOH_RUNTIME in the manager's environment is passed on instead.
    node_runtime: Literal["compact", "zenoh"] = "compact"
    credentials: str = ""  # a credentials folder (cross security init): a secure launch
    tls: bool = False  # a secure launch's links over tls/ with mutual authentication (cross.tls)
    user: str = ""  # whom the manager authenticates as to another hub (default: its only team)
    best_effort_udp: bool = False  # a UDP link beside each TCP one for best-effort traffic (cross.links)


class Restart(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """How the manager restarts processes (capped exponential backoff, intensity limit)."""

    policy: Literal["on-failure", "always", "never"] = "on-failure"
    backoff_initial_s: PositiveSeconds = 0.1
    backoff_cap_s: PositiveSeconds = 5.0
    max_restarts: Annotated[int, msgspec.Meta(ge=0)] = 5  # within window_s, else FATAL
    window_s: PositiveSeconds = 30.0
    stable_after_s: PositiveSeconds = 10.0  # a run this long resets the backoff
    heartbeat_timeout_s: PositiveSeconds = 1.0
    startup_grace_s: PositiveSeconds = 15.0  # time allowed before the first heartbeat


class Run(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    name: Chunk = "cross"  # the manager's name: cross/manager/<name>/status
    folder: str = "runs"  # each launch writes <folder>/<name>-<time>/
    mode: Literal["lockstep", "realtime"] = "lockstep"
    single_process: bool = False
    # Without single_process: a process for each role of each robot, or one for each robot that
    # holds its roles on one session (a robot's host then runs one process, not six).
    process_per: Literal["role", "robot"] = "role"
    stop_timeout_s: PositiveSeconds = 3.0
    restart: Restart = msgspec.field(default_factory=Restart)


class Process(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """A process run as ``python -m <module> --params-json <params> <args>``, or as ``command``."""

    name: Chunk
    module: str = ""
    command: list[str] = []  # "{python}" in an item is this interpreter
    args: list[str] = []
    params: dict[str, Any] = {}
    env: dict[str, str] = {}
    exit_with: bool = False  # its exit 0 ends the launch (like docker compose --exit-code-from)
    forward_stdout: bool = False  # its stdout lines also go to the manager's stdout
    heartbeat: bool = True  # it runs a node shell: watch its heartbeat for hangs
    restart: Literal["on-failure", "always", "never"] | None = None  # default: run.restart.policy
    user: str = ""  # in a secure launch, the credential it presents (e.g. "sim", "observer")
    # With run.single_process (and no credentials), the roles run inside this process, on its
    # session: its module takes them as `--units-json` (the simulator does, sparing every
    # sensor and command a trip between two processes).
    hosts_roles: bool = False
    # The liveliness tokens its sessions declare (each beats on its heartbeat key): the only
    # tokens and heartbeats the manager counts for it. Default: the bridge's for `sim`.
    liveliness: list[str] | None = None
    needed: bool = True  # a finite launch ends (exit 1) when it is FATAL
    # A module whose check_params(params) checks its params before anything starts (default:
    # `module` itself, if it has that function).
    params_check: str = ""


ROLE_MODULE = "processes.{role}"
ROLE_PARAMS_CHECK = "processes.params_check"


class Robots(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """Robots of one team running the same roles: one process per (robot, role)."""

    team: Chunk
    robots: list[Annotated[int, msgspec.Meta(ge=0)]]
    roles: list[Chunk]
    module: str = ROLE_MODULE
    params: dict[str, Any] = {}
    role_params: dict[str, dict[str, Any]] = {}  # per role, over params
    # A module whose check_robots_params(roles, shared, params, role_params) checks the entry
    # before anything starts; default: the project's own roles' check, when `module` is theirs.
    params_check: str = ""


class Compose(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    zenoh: Zenoh = msgspec.field(default_factory=Zenoh)
    run: Run = msgspec.field(default_factory=Run)
    params: dict[str, Any] = {}
    process: list[Process] = []
    robots: list[Robots] = []


class ProcessSpec(msgspec.Struct, kw_only=True):
    """One process the manager runs, fully resolved."""

    name: str
    argv: list[str]
    env: dict[str, str] = {}
    exit_with: bool = False
    forward_stdout: bool = False
    heartbeat: bool = True
    restart: Literal["on-failure", "always", "never"] = "on-failure"
    beats: dict[str, str] = {}  # heartbeat key -> liveliness token, of every node it runs
    needed: bool = True


# --- loading ----------------------------------------------------------------------------------


def load(path: str | Path, overrides: list[str] = ()) -> Compose:
    """The compose file at ``path`` with ``overrides`` (``key=value``) applied, validated."""
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ComposeError(f"{path}: no such compose file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ComposeError(f"{path}: cannot be read: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ComposeError(f"{path}: not valid TOML: {exc}") from None
    for item in overrides:
        apply_set(doc, item)
    interpolate(doc, doc, path)
    try:
        compose = msgspec.convert(doc, Compose)
    except msgspec.ValidationError as exc:
        raise ComposeError(f"{path}: {exc}{_got(doc, str(exc))}") from None
    check(compose, path)
    return compose


def _got(doc: dict[str, Any], message: str) -> str:
    """`` (got VALUE)`` for the value at the path a msgspec message ends with, if it is there."""
    _, sep, at = message.rpartition(" - at `$")
    node: Any = doc
    for part in re.findall(r"\.([^.\[`]+)|\[(\d+)\]", at.rstrip("`")) if sep else ():
        name, index = part
        try:
            node = node[int(index)] if index else node[name]
        except (KeyError, IndexError, TypeError):
            return ""
    return f" (got {node!r})" if sep and not isinstance(node, (dict, list)) else ""


# --- expansion --------------------------------------------------------------------------------


def hub_session(compose: Compose) -> SessionConfig:
    """The manager's session settings (in a secure launch, a hub authenticates and applies the
    access control; a manager that connects out presents its user's credential)."""
    z = compose.zenoh
    secure: dict[str, Any] = {}
    if z.credentials:
        if z.mode != "client":
            users = security.users_path(z.credentials)
            secure["users"] = str(users)
            if not z.connect:
                # The team hub applies the rules. A robot's hub, which links to the team hub,
                # admits only its team's users on its own loopback, and the team hub judges
                # everything it forwards (the robot's hub sees the team hub's link as nobody's).
                secure["access_control"] = security.access_control(security.teams_in(users))
        if z.connect or z.mode == "client":
            secure["credentials"] = str(security.credential_path(z.credentials, manager_user(compose)))
    return SessionConfig(
        mode=z.mode, listen=[] if z.mode == "client" else _links(compose, z.listen, False),
        connect=_links(compose, z.connect, True), multicast_scouting=z.multicast_scouting, lease_s=z.lease_s,
        metadata={"role": "manager", "manager": compose.run.name}, **secure,
    )


def _links(compose: Compose, endpoints: list[str], connecting: bool | None = None) -> list[str]:
    """``endpoints`` as sessions use them: TLS (``zenoh.tls``), a hub's with UDP beside TCP (``best_effort_udp``)."""
    if compose.zenoh.best_effort_udp and connecting is not None:
        return links.paired(endpoints, connecting)
    return tls.as_tls(endpoints) if compose.zenoh.tls else list(endpoints)


def _reachable(endpoint: str) -> str:
    """An endpoint a local child can connect to: a wildcard listen address becomes loopback."""
    for wildcard in ("0.0.0.0", "[::]"):
        endpoint = endpoint.replace(f"/{wildcard}:", "/127.0.0.1:")
    return endpoint


def node_session(compose: Compose) -> SessionConfig:
    """The session settings the manager gives its children: peers of its hub, or clients of the
    hub with ``node_mode = "client"`` or in a secure launch (each child's credential is added per
    process: :func:`cross.compose_processes.processes`). Clients keep a robot's own traffic on its
    own hub, and tell no other host of loopback endpoints it could not reach."""
    z = compose.zenoh
    hub = _links(compose, z.connect if z.mode == "client" else [_reachable(e) for e in z.listen])
    best_effort = list(links.BEST_EFFORT_KEYS) if z.best_effort_udp else []
    if z.credentials or z.node_mode == "client":
        return SessionConfig(mode="client", listen=[], connect=hub, multicast_scouting=False, lease_s=z.lease_s,
                             best_effort=best_effort)
    return SessionConfig(mode="peer", listen=list(z.node_listen), connect=hub, multicast_scouting=z.multicast_scouting,
                         lease_s=z.lease_s, best_effort=best_effort)


def node_runtime_env(compose: Compose) -> dict[str, str]:
    """The children's runtime settings: NumPy's instruction set (:data:`cross.config.NUMERIC_ENV`)
    and zenoh's runtime as ``zenoh.node_runtime`` chooses; the manager's environment goes over them."""
    return {**NUMERIC_ENV, **({"ZENOH_RUNTIME": COMPACT_RUNTIME} if compose.zenoh.node_runtime == "compact" else {})}
