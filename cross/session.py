"""Opening zenoh sessions: the one place that turns a :class:`SessionConfig` into a zenoh config.

Every session of the project is opened here, in a context manager, so it is closed on every exit
path; pair it with :mod:`cross.shutdown` so SIGTERM leaves through that path too.

Example::

    with open_session(SessionConfig(connect=["tcp/127.0.0.1:7447"])) as session:
        session.put("cross/blue/1/vision/percepts", encode(msg), encoding=encoding_of(Percepts))
"""

from __future__ import annotations

import contextlib
import json
import time
from collections.abc import Iterator
from pathlib import Path

import msgspec
import zenoh

from cross import link_gate, links, security, tls
from cross.config import ConfigError, SessionConfig

_KEEP_ALIVES_PER_LEASE = 4
# A lost link is retried every quarter second at first, and at least every half second: a robot
# whose radio comes back must rejoin within a second or so (zenoh's default backs off to 4 s).
_CONNECT_RETRY = {"period_init_ms": 250, "period_max_ms": 500, "period_increase_factor": 2}
_SCOUTING_DELAY_S = 0.5  # zenoh's default scouting/delay: the longest a router's open waits for its links
_LINK_POLL_S = 0.002
_PEER_SETTLE_S = 0.05  # after the links to peers are up, for their declarations (see _await_links)
_log_initialised = False


def zenoh_config(cfg: SessionConfig) -> zenoh.Config:
    """The zenoh configuration that ``cfg`` describes.

    Raises :class:`ConfigError` if a credential or users file of ``cfg`` cannot be used.
    """
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(cfg.mode))
    conf.insert_json5("listen/endpoints", json.dumps(cfg.listen))
    conf.insert_json5("connect/endpoints", json.dumps(cfg.connect))
    conf.insert_json5("scouting/multicast/enabled", json.dumps(cfg.multicast_scouting))
    conf.insert_json5("transport/link/tx/lease", json.dumps(round(cfg.lease_s * 1000)))
    conf.insert_json5("transport/link/tx/keep_alive", json.dumps(_KEEP_ALIVES_PER_LEASE))
    conf.insert_json5("connect/retry", json.dumps(_CONNECT_RETRY))
    if cfg.mode == "router" and not cfg.multicast_scouting:
        # zenoh holds a router's open for its scouting delay (500 ms by default), the time to
        # reach the nodes it connects to: open_session waits for those links itself instead,
        # and a hub that connects to nothing has nothing to wait for.
        conf.insert_json5("scouting/delay", "0")
    if cfg.metadata:
        conf.insert_json5("metadata", json.dumps(cfg.metadata))
    auth: dict[str, str] = {}
    if cfg.credentials:
        auth["user"], auth["password"] = security.read_credential(cfg.credentials)
    if cfg.users:
        auth["dictionary_file"] = security.check_users_file(cfg.users)
    if auth:
        conf.insert_json5("transport/auth/usrpwd", json.dumps(auth))
    if cfg.access_control:
        conf.insert_json5("access_control", json.dumps(cfg.access_control))
    for path, value in links.zenoh_options(cfg.listen + cfg.connect, cfg.best_effort).items():
        conf.insert_json5(path, json.dumps(value))
    if tls.uses_tls(cfg.listen + cfg.connect):
        conf.insert_json5("transport/link/tls", json.dumps(_tls_settings(cfg, auth.get("user", ""))))
    return conf


def _tls_settings(cfg: SessionConfig, user: str) -> dict[str, object]:
    """TLS from the credentials folder of the session's credential (or a hub's users file)."""
    source = cfg.credentials or cfg.users
    if not source:
        raise ConfigError("a tls/ endpoint needs a credentials folder (cross security init), "
                          "given as the session's credentials")
    return tls.zenoh_settings(Path(source).parent, user, listening=tls.uses_tls(cfg.listen),
                              connecting=tls.uses_tls(cfg.connect))


class Unreachable(ConfigError):
    """A client session could not join a router at any of its endpoints: nothing runs there, or
    the router refused the session's credentials (zenoh tells the two apart only in its logs)."""


@contextlib.contextmanager
def open_session(cfg: SessionConfig) -> Iterator[zenoh.Session]:
    """A zenoh session opened with ``cfg``, closed when the block exits, however it exits.

    Raises :class:`ConfigError` (one line) if zenoh refuses the settings, e.g. a port in use.
    """
    global _log_initialised
    if not _log_initialised:
        # zenoh's own logging stays at errors unless RUST_LOG says otherwise.
        zenoh.init_log_from_env_or("error")
        _log_initialised = True
    # a hub's UDP links to the team hub pass through gates that open with its TCP links, and its
    # UDP listener behind a relay that repairs a lost open-ack (cross.link_gate, cross.link_listen)
    gates = link_gate.Gates(cfg.connect, cfg.listen)
    try:
        session = zenoh.open(zenoh_config(msgspec.structs.replace(cfg, connect=gates.endpoints, listen=gates.listen)))
    except zenoh.ZError as exc:
        gates.close()
        if cfg.mode == "client" and "Unable to connect" in str(exc):
            raise Unreachable(f"cannot connect to {', '.join(cfg.connect)}: nothing runs there, "
                              "or it refused this session's credentials") from None
        raise ConfigError(f"zenoh session (listen {cfg.listen}, connect {cfg.connect}): {exc}") from None
    except BaseException:
        gates.close()
        raise
    with session, gates.following(session):
        if cfg.mode == "router" and cfg.connect and not cfg.multicast_scouting:
            _await_links(session, len(cfg.connect))
        yield session


def _await_links(session: zenoh.Session, wanted: int) -> None:
    """Until ``session`` is linked to ``wanted`` nodes and has their declarations, or zenoh's
    own scouting delay passed (a node that is not up yet is linked later, by the connect retries).

    zenoh tells when a link is up but not when the other side's declarations (its subscribers,
    its tokens) are in. A peer's came 1-3 ms after the link on loopback: linked to peers only,
    this waits ``_PEER_SETTLE_S`` more. Another router's came about 100 ms after it, and a
    manager's check for a second manager on its hub needs them: linked to a router, the whole
    delay is kept."""
    deadline = time.monotonic() + _SCOUTING_DELAY_S
    while time.monotonic() < deadline:
        routers, peers = list(session.info.routers_zid()), list(session.info.peers_zid())
        if len(routers) + len(peers) >= wanted:
            settled = deadline if routers else min(deadline, time.monotonic() + _PEER_SETTLE_S)
            time.sleep(max(0.0, settled - time.monotonic()))
            return
        time.sleep(_LINK_POLL_S)
