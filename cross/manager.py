"""The manager: ``cross launch``. Opens the hub session, runs the supervisor, answers status.

The manager's session is the launch's hub (a router on ``tcp/127.0.0.1:7447`` by default); every
child is a peer that connects to it, learns of the others by gossip and links to them directly.
The manager spawns children only after its session is open, with ``subprocess`` (which spawns,
never forks the session), hears their heartbeats and liveliness, and answers the queryable
``cross/manager/<name>/status`` with a :class:`Status`. SIGINT/SIGTERM stop every child in
reverse order, then the session closes.

Run folder: ``<run.folder>/<run.name>-<UTC time>/`` holds ``manager.log``, one ``<process>.log``
per process (appended across restarts) and ``compose.json``, the resolved compose file.
"""

from __future__ import annotations

import json
import logging
import os
import sys
import time
from pathlib import Path
from typing import IO

import msgspec
import zenoh

from cross import keys
from cross.codec import Decoder, encode, encoding_of
from cross.compose import Compose, ComposeError, hub_session, node_runtime_env, node_session
from cross.compose_processes import finite, processes
from cross.config import to_env
from cross.messages import Heartbeat, Status
from cross.preflight import check_params, make_run_folder, other_manager
from cross.session import open_session
from cross.shutdown import Shutdown
from cross.supervisor import Supervisor

WATCH_PERIOD_S = 0.02
_log = logging.getLogger("cross.manager")


def _log_to(folder: Path) -> None:
    fmt = logging.Formatter("%(asctime)s %(levelname)s %(message)s")
    log = logging.getLogger("cross")
    log.setLevel(logging.INFO)
    for handler in (logging.StreamHandler(sys.stderr), logging.FileHandler(folder / "manager.log")):
        handler.setFormatter(fmt)
        log.addHandler(handler)


class _Watch:
    """What the manager hears on its session, handed to the supervisor on the main thread."""

    def __init__(self, session: zenoh.Session, name: str, supervisor: Supervisor) -> None:
        self.name, self.supervisor = name, supervisor
        self.decoder = Decoder()
        self.beats = session.declare_subscriber(keys.HEARTBEATS, zenoh.handlers.RingChannel(4096))
        self.bridge_beats = session.declare_subscriber(keys.SIM_HEARTBEAT, zenoh.handlers.RingChannel(64))
        self.tokens = session.liveliness().declare_subscriber(
            keys.LIVELINESS, zenoh.handlers.RingChannel(4096), history=True
        )
        self.status = session.declare_queryable(keys.manager_status_key(name))

    def once(self, now: float) -> None:
        """Hand over heartbeats and lost tokens, let the supervisor act, answer status queries."""
        for beats in (self.beats, self.bridge_beats):
            while (sample := beats.try_recv()) is not None:
                key = str(sample.key_expr)
                beat = self.decoder.decode(key, sample.payload.to_bytes(), Heartbeat, str(sample.encoding))
                if beat is not None:
                    self.supervisor.heartbeat(key, beat.pid, now, beat.decode_errors)
        while (sample := self.tokens.try_recv()) is not None:
            if sample.kind == zenoh.SampleKind.DELETE:
                self.supervisor.token_lost(str(sample.key_expr), now)
        self.supervisor.tick(now)
        while (query := self.status.try_recv()) is not None:
            reply = Status(stamp_ns=time.time_ns(), manager=self.name, pid=os.getpid(),
                           processes=self.supervisor.status(time.monotonic()))
            # On its own key, not the query's: replies on one key are consolidated into one, so a
            # query of every manager (cross/manager/*/status) would hear only one of them.
            query.reply(keys.manager_status_key(self.name), encode(reply), encoding=encoding_of(Status))
            query.drop()


class HumanLines:
    """Where forwarded stdout goes without ``--json``: a line that is a JSON object (a trial's
    result) is shown as ``key=value`` pairs (a nested object or list as compact JSON), any other
    line as it is."""

    def __init__(self, out: IO[str]) -> None:
        self.out = out

    def write(self, line: str) -> None:
        try:
            doc = json.loads(line)
        except ValueError:
            doc = None
        if isinstance(doc, dict):
            line = " ".join(f"{k}={_shown(v)}" for k, v in doc.items()) + "\n"
        self.out.write(line)

    def flush(self) -> None:
        self.out.flush()


def _shown(value: object) -> str:
    return json.dumps(value, separators=(",", ":")) if isinstance(value, (dict, list)) else str(value)


def launch(compose: Compose, json_lines: bool = False, source: Path | str = "compose file", checked: bool = False) -> int:
    """Run the launch that ``compose`` (read from ``source``) describes until SIGINT/SIGTERM or
    an ``exit_with`` process ends; returns the manager's exit code (0, or the failed ``exit_with``
    process's, or 1 when a finite launch lost a process it needs). Lines that processes forward go
    to stdout as they are with ``json_lines``, else in :class:`HumanLines`.

    Raises :class:`ComposeError` (one line; nothing spawned, nothing written) for parameters a
    process would refuse (unless the caller ``checked`` them), another manager, or no run folder."""
    if not checked:
        check_params(compose, Path(source))
    shutdown = Shutdown().install()
    name = compose.run.name
    # The hub first: if its port is taken, the launch fails before it writes anything.
    hub = hub_session(compose)
    with open_session(hub) as session:
        if (other := other_manager(session, compose)) is not None:
            raise ComposeError(other)
        folder = _run_folder(compose, source, ", ".join(hub.listen or hub.connect), checked)
        supervisor = Supervisor(processes(compose), compose.run.restart, folder, _child_env(compose, folder),
                                compose.run.stop_timeout_s, sys.stdout if json_lines else HumanLines(sys.stdout),
                                finite=finite(compose))
        watch = _Watch(session, name, supervisor)
        token = session.liveliness().declare_token(keys.manager_liveliness_key(name))
        try:
            supervisor.start_all()
            while not shutdown and supervisor.outcome is None:
                watch.once(time.monotonic())
                shutdown.wait(WATCH_PERIOD_S)
        finally:
            if shutdown.signal is not None:
                _log.info("manager %s: signal %d: stopping", name, shutdown.signal)
            supervisor.stop_all()
            token.undeclare()
    _log.info("manager %s: done", name)
    if supervisor.failure is not None:
        print(f"error: {supervisor.failure}", file=sys.stderr, flush=True)
    return supervisor.outcome or 0


def _run_folder(compose: Compose, source: Path | str, hub: str, checked: bool) -> Path:
    """The launch's run folder, made: the manager's log in it, the compose file as resolved, and
    the log's first line (the folder, the hub, who checked the parameters)."""
    folder = make_run_folder(compose, source)
    _log_to(folder)
    (folder / "compose.json").write_bytes(msgspec.json.format(msgspec.json.encode(compose)))
    _log.info("manager %s: run folder %s, hub %s, parameters checked %s", compose.run.name, folder, hub,
              "by the caller" if checked else "here")
    return folder


def _child_env(compose: Compose, folder: Path) -> dict[str, str]:
    return {
        **node_runtime_env(compose), **os.environ, **to_env(node_session(compose)),
        "CROSS_RUN_FOLDER": str(folder.resolve()), "CROSS_MANAGER": compose.run.name,
        "CROSS_MANAGER_PID": str(os.getpid()), "PYTHONUNBUFFERED": "1",
    }
