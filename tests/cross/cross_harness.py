"""Helpers of the runtime's tests: free loopback ports, child environments, bounded waits, and
``cross launch`` driven from a test. (A module of its own name: ``conftest`` is shared by every
test folder.)"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

from cross import codec, keys
from cross.config import SessionConfig, free_port
from cross.messages import Status
from cross.session import open_session

HERE = Path(__file__).resolve().parent
DATA = HERE / "data"


def endpoint(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


def child_env(**extra: str) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(HERE), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env.update(extra)
    return env


def wait_for(predicate: Callable[[], object], timeout_s: float, every_s: float = 0.02):
    """The first truthy value of ``predicate`` within ``timeout_s``, else None (bounded loop)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(every_s)
    return None


def alive(session, key: str) -> bool:
    """Whether a liveliness token matching ``key`` is declared now."""
    return any(reply.ok is not None for reply in session.liveliness().get(key, timeout=1.0))


def all_running(names):
    """A predicate on a status by name: every process of ``names`` runs."""
    return lambda status: all(status[n].state == "running" for n in names)


def role_command(hub_endpoint: str, *args: str) -> list[str]:
    return [sys.executable, "-m", "cross_roles", "--zenoh-connect", hub_endpoint, *args]


class Launch:
    """``cross launch`` of a compose file on a fresh port, with a client session on its hub."""

    def __init__(self, compose: str, run_folder: Path, *extra: str):
        port = free_port()
        self.hub = endpoint(port)
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "cross.cli", "launch", str(DATA / compose),
             "--set", f'zenoh.listen=["{self.hub}"]', "--set", f'run.folder="{run_folder}"', *extra],
            env=child_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            start_new_session=True,
        )
        self._closing = contextlib.ExitStack()
        self.session = self._closing.enter_context(
            open_session(SessionConfig(mode="peer", listen=[], connect=[self.hub]))
        )
        self.decoder = codec.Decoder()

    def status(self) -> dict[str, object] | None:
        """The manager's processes by name, or None if it did not answer."""
        for reply in self.session.get(keys.manager_status_key("*"), timeout=1.0):
            if reply.ok is not None:
                msg = self.decoder.decode("status", reply.ok.payload.to_bytes(), Status)
                if msg is not None:
                    return {p.name: p for p in msg.processes}
        return None

    def until(self, predicate, timeout_s: float):
        """The status of the first answer that satisfies ``predicate`` within ``timeout_s``."""
        return wait_for(lambda: (s := self.status()) is not None and predicate(s) and s, timeout_s, 0.05)

    def stop(self) -> tuple[int, str, str]:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        out, err = self.proc.communicate(timeout=20)
        return self.proc.returncode, out, err

    def close(self) -> None:
        """Kill the manager's group if it still runs; close the client session."""
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
        self.proc.wait(10)
        self._closing.close()
