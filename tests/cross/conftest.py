"""Shared helpers of the runtime's tests: free loopback ports, sessions, role subprocesses."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from cross.config import SessionConfig
from cross.session import open_session

HERE = Path(__file__).resolve().parent


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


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


@pytest.fixture
def hub() -> Iterator[tuple[str, object]]:
    """A peer session listening on a fresh loopback port: (its endpoint, the session)."""
    port = free_port()
    with open_session(SessionConfig(listen=[endpoint(port)], connect=[])) as session:
        yield endpoint(port), session


@pytest.fixture
def spawn() -> Iterator[Callable[..., subprocess.Popen]]:
    """Starts subprocesses in their own process group; kills whatever is left at the end."""
    started: list[subprocess.Popen] = []

    def start(args: list[str], **kwargs) -> subprocess.Popen:
        kwargs.setdefault("env", child_env())
        proc = subprocess.Popen(args, start_new_session=True, **kwargs)
        started.append(proc)
        return proc

    yield start
    for proc in started:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)


def role_command(hub_endpoint: str, *args: str) -> list[str]:
    return [sys.executable, "-m", "testroles", "--zenoh-connect", hub_endpoint, *args]


def alive(session, key: str) -> bool:
    """Whether a liveliness token matching ``key`` is declared now."""
    return any(reply.ok is not None for reply in session.liveliness().get(key, timeout=1.0))
