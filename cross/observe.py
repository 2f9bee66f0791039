"""Looking at a running system from outside: ``cross status`` and ``cross echo``."""

from __future__ import annotations

import json
import queue
import sys
from typing import IO

import msgspec

from cross import keys
from cross.codec import Decoder
from cross.config import SessionConfig
from cross.messages import ALL, Message, Status, schema_of
from cross.session import open_session
from cross.shutdown import Shutdown
from cross.view.snapshot import ViewState

_BY_SCHEMA: dict[str, type[Message]] = {schema_of(cls): cls for cls in (*ALL, ViewState)}
_COLUMNS = {
    "name": "name", "pid": "pid", "state": "state", "uptime_s": "uptime s", "restarts": "restarts",
    "last_exit": "last exit", "heartbeat_age_s": "heartbeat age s",
    "decode_errors": "refused",
}


def query_status(cfg: SessionConfig, manager: str = "*", timeout_s: float = 2.0) -> list[Status]:
    """The status of every manager that answers within ``timeout_s`` (``manager`` may be ``*``)."""
    decoder = Decoder()
    found = []
    with open_session(cfg) as session:
        for reply in session.get(keys.manager_status_key(manager), timeout=timeout_s):
            if reply.ok is not None:
                sample = reply.ok
                status = decoder.decode(str(sample.key_expr), sample.payload.to_bytes(), Status, str(sample.encoding))
                if status is not None:
                    found.append(status)
    return sorted(found, key=lambda s: s.manager)


def print_status(statuses: list[Status], as_json: bool, out: IO[str] = sys.stdout) -> None:
    """A table per manager, or one JSON document (a list of Status objects)."""
    if as_json:
        out.write(msgspec.json.encode(statuses).decode() + "\n")
        return
    from rich.console import Console
    from rich.table import Table

    # A pipe gets whole names rather than a table folded to 80 columns.
    console = Console(file=out, width=None if out.isatty() else 160)
    for status in statuses:
        table = Table(title=f"manager {status.manager} (pid {status.pid})")
        for header in _COLUMNS.values():
            table.add_column(header, no_wrap=True)
        for proc in status.processes:
            row = msgspec.structs.asdict(proc)
            table.add_row(*("-" if row[c] is None else str(row[c]) for c in _COLUMNS))
        console.print(table)


def echo(cfg: SessionConfig, key_expr: str, as_json: bool, count: int | None, out: IO[str] = sys.stdout) -> int:
    """Print what arrives on ``key_expr``, decoded by its schema, until ``count`` messages or a
    signal; returns how many were printed. Undecodable payloads are counted and logged, not printed."""
    shutdown = Shutdown().install()
    decoder = Decoder()
    inbox: queue.SimpleQueue = queue.SimpleQueue()
    printed = 0
    with open_session(cfg) as session:
        sub = session.declare_subscriber(key_expr, inbox.put)
        shutdown.on_request(lambda: inbox.put(None))  # see Shutdown.on_request
        while not shutdown and (count is None or printed < count):
            try:
                sample = inbox.get(timeout=0.1)
            except queue.Empty:
                continue
            if sample is None:
                continue
            key, encoding = str(sample.key_expr), str(sample.encoding)
            cls = _BY_SCHEMA.get(encoding.partition(";")[2])
            if cls is None:
                line = {"key": key, "encoding": encoding, "bytes": len(sample.payload.to_bytes())}
                out.write((json.dumps(line) if as_json else f"{key}: {encoding}, {line['bytes']} bytes") + "\n")
            else:
                msg = decoder.decode(key, sample.payload.to_bytes(), cls, encoding)
                if msg is None:
                    continue
                if as_json:
                    line = {"key": key, "type": schema_of(cls), "message": msgspec.to_builtins(msg)}
                    out.write(json.dumps(line) + "\n")
                else:
                    out.write(f"{key}: {msg!r}\n")
            out.flush()
            printed += 1
        sub.undeclare()
    return printed
