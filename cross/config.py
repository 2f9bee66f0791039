"""Session settings: one Struct, built from a compose section, the environment and flags.

Precedence, lowest first: the defaults below (or the compose file's section), then the
environment (``CROSS_ZENOH_MODE``, ``CROSS_ZENOH_CONNECT``, ``CROSS_ZENOH_LISTEN``,
``CROSS_ZENOH_MULTICAST``, ``CROSS_ZENOH_LEASE_S``, ``CROSS_ZENOH_CREDENTIALS``; endpoint lists are
comma-separated), then
command-line flags (:func:`add_session_flags`). The manager hands its children their settings
through the environment, so every process of a launch joins the launch's hub.

Local default: a peer on loopback that connects to the hub at ``tcp/127.0.0.1:7447`` and listens
on a free loopback port (so other peers, told of it by gossip, can link to it directly), with
multicast scouting off.

Secure sessions (:mod:`cross.security`): ``credentials`` is the path of this session's credential
file (``user:password``), which it presents to the hub; a hub also has ``users`` (the dictionary
of every user it admits) and ``access_control`` (its rules).
"""

from __future__ import annotations

import argparse
import json
import os
import socket
from collections.abc import Mapping
from typing import Annotated, Any, Literal

import msgspec

HUB = "tcp/127.0.0.1:7447"
LOOPBACK_ANY_PORT = "tcp/127.0.0.1:0"
#: zenoh's runtime (``ZENOH_RUNTIME``, read once when a process first uses zenoh) with all its
#: work on one thread instead of five runtimes' six or more. The manager gives it to its
#: children (``zenoh.node_runtime = "compact"``): 25 processes of a match on two cores then
#: switch between far fewer threads (a whole match with every role in its own process used 19 %
#: less CPU and ran 30 % faster).
COMPACT_RUNTIME = "(app: (worker_threads: 1), acc: (handover: app), tx: (handover: app), rx: (handover: app), net: (handover: app))"

Mode = Literal["peer", "client", "router"]
_MODES = ("peer", "client", "router")


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    """A loopback port that nothing holds now (TCP, or UDP with ``socket.SOCK_DGRAM``): for a
    launch's hub, a benchmark's probe, a test's session."""
    with socket.socket(socket.AF_INET, kind) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


class ConfigError(ValueError):
    """A setting a user gave that cannot be used; the message is one line naming it."""


def params_json(text: str, flag: str = "--params-json") -> dict:
    """A process's parameters as the manager passes them: a JSON object; raises ConfigError."""
    try:
        params = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{flag}: not JSON ({exc})") from None
    if not isinstance(params, dict):
        raise ConfigError(f"{flag}: expected a JSON object")
    return params


class SessionConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """Everything a zenoh session of this project is opened with."""

    mode: Mode = "peer"
    listen: list[str] = msgspec.field(default_factory=lambda: [LOOPBACK_ANY_PORT])
    connect: list[str] = msgspec.field(default_factory=lambda: [HUB])
    multicast_scouting: bool = False
    lease_s: Annotated[float, msgspec.Meta(gt=0.1, le=60)] = 1.5
    metadata: dict[str, str] = {}
    credentials: str = ""  # path of this session's credential file; "" = no authentication
    users: str = ""  # a hub's users file: it admits only these users
    access_control: dict[str, Any] = {}  # a hub's zenoh access_control section
    # key expressions this session publishes best effort (cross.links: zenoh.best_effort_udp)
    best_effort: list[Annotated[str, msgspec.Meta(pattern=r"^[a-z0-9_*/@-]+$")]] = []


def _endpoints(text: str) -> list[str]:
    return [part.strip() for part in text.split(",") if part.strip()]


def from_env(base: SessionConfig, environ: Mapping[str, str] | None = None) -> SessionConfig:
    """``base`` overridden by the ``CROSS_ZENOH_*`` variables of ``environ`` (default: os.environ)."""
    env = os.environ if environ is None else environ
    changes: dict[str, object] = {}
    if (mode := env.get("CROSS_ZENOH_MODE")) is not None:
        if mode not in _MODES:
            raise ConfigError(f"CROSS_ZENOH_MODE: {mode!r} is not one of {', '.join(_MODES)}")
        changes["mode"] = mode
    if (connect := env.get("CROSS_ZENOH_CONNECT")) is not None:
        changes["connect"] = _endpoints(connect)
    if (listen := env.get("CROSS_ZENOH_LISTEN")) is not None:
        changes["listen"] = _endpoints(listen)
    if (multicast := env.get("CROSS_ZENOH_MULTICAST")) is not None:
        if multicast not in ("0", "1"):
            raise ConfigError(f"CROSS_ZENOH_MULTICAST: {multicast!r}, expected 0 or 1")
        changes["multicast_scouting"] = multicast == "1"
    if (lease := env.get("CROSS_ZENOH_LEASE_S")) is not None:
        try:
            changes["lease_s"] = float(lease)
        except ValueError:
            raise ConfigError(f"CROSS_ZENOH_LEASE_S: {lease!r} is not a number of seconds") from None
    if (credentials := env.get("CROSS_ZENOH_CREDENTIALS")) is not None:
        changes["credentials"] = credentials
    if (best_effort := env.get("CROSS_ZENOH_BEST_EFFORT")) is not None:
        changes["best_effort"] = _endpoints(best_effort)
    return validated(msgspec.structs.replace(base, **changes), "environment")


def to_env(cfg: SessionConfig) -> dict[str, str]:
    """The environment variables that make :func:`from_env` give ``cfg`` back (metadata and a
    hub's ``users`` and ``access_control`` aside: those stay with the hub)."""
    return {
        "CROSS_ZENOH_MODE": cfg.mode,
        "CROSS_ZENOH_CONNECT": ",".join(cfg.connect),
        "CROSS_ZENOH_LISTEN": ",".join(cfg.listen),
        "CROSS_ZENOH_MULTICAST": "1" if cfg.multicast_scouting else "0",
        "CROSS_ZENOH_LEASE_S": repr(cfg.lease_s),
        "CROSS_ZENOH_CREDENTIALS": cfg.credentials,
        "CROSS_ZENOH_BEST_EFFORT": ",".join(cfg.best_effort),
    }


def add_session_flags(parser: argparse.ArgumentParser) -> None:
    """Add ``--zenoh-mode``, ``--zenoh-connect``, ``--zenoh-listen`` (both repeatable) and
    ``--zenoh-credentials``."""
    group = parser.add_argument_group("zenoh session")
    group.add_argument("--zenoh-mode", choices=_MODES, help="session mode (default: peer)")
    group.add_argument(
        "--zenoh-connect", action="append", metavar="ENDPOINT",
        help=f"endpoint to connect to, repeatable (default: {HUB})",
    )
    group.add_argument(
        "--zenoh-listen", action="append", metavar="ENDPOINT",
        help=f"endpoint to listen on, repeatable (default: {LOOPBACK_ANY_PORT})",
    )
    group.add_argument(
        "--zenoh-credentials", metavar="FILE",
        help="credential file (user:password, mode 0600) this session presents to a secure hub",
    )


def session_config(
    args: argparse.Namespace,
    base: SessionConfig | None = None,
    environ: Mapping[str, str] | None = None,
    metadata: Mapping[str, str] | None = None,
) -> SessionConfig:
    """The settings of a process: ``base``, then the environment, then the flags of ``args``."""
    cfg = from_env(base or SessionConfig(), environ)
    changes: dict[str, object] = {}
    if getattr(args, "zenoh_mode", None):
        changes["mode"] = args.zenoh_mode
    if getattr(args, "zenoh_connect", None):
        changes["connect"] = list(args.zenoh_connect)
    if getattr(args, "zenoh_listen", None):
        changes["listen"] = list(args.zenoh_listen)
    if getattr(args, "zenoh_credentials", None):
        changes["credentials"] = args.zenoh_credentials
    if metadata:
        changes["metadata"] = {**cfg.metadata, **metadata}
    return validated(msgspec.structs.replace(cfg, **changes), "command line")


def validated(cfg: SessionConfig, origin: str) -> SessionConfig:
    """``cfg`` after checking its values (``replace`` does not validate); errors name ``origin``."""
    try:
        return msgspec.convert(msgspec.to_builtins(cfg), SessionConfig)
    except msgspec.ValidationError as exc:
        raise ConfigError(f"{origin}: zenoh settings: {exc}") from None


#: NumPy picks its vector code by the CPU at import, and its AVX-512 versions of the
#: transcendental functions round differently from the AVX2 ones, so a seeded trial played on an
#: AVX-512 machine ended otherwise than on an AVX2 one. The OpenBLAS that NumPy's wheels bundle
#: (its matrix products and LAPACK) picks its kernels by the CPU at load as well: on an Ice Lake
#: host its SkylakeX kernels ended 4 of the 20 frozen trials otherwise than its Haswell ones.
#: Held at AVX2 (X86_V3, Haswell), the children compute the same numbers on every x86-64 machine
#: that has it. OpenBLAS also starts a thread per core as it loads, which spins for about 0.1 CPU-s
#: in every process that imports NumPy, and may share a large product among as many threads as
#: the machine has cores: with one thread the frozen trials replay as they did, and no machine
#: splits a product otherwise than another.
NUMERIC_ENV = {"NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR", "OPENBLAS_CORETYPE": "Haswell",
               "OPENBLAS_NUM_THREADS": "1"}
