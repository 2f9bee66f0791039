"""Fixtures of the runtime's tests: a hub session, subprocesses and launches cleaned up after."""

from __future__ import annotations

import os
import signal
import subprocess
from collections.abc import Callable, Iterator

import pytest

from cross.config import SessionConfig
from cross.session import open_session
from cross_harness import Launch, child_env, endpoint, free_port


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


@pytest.fixture
def launch(tmp_path) -> Iterator[Callable[..., Launch]]:
    """Starts ``cross launch`` of a compose file in tests/cross/data; closes every launch at the end."""
    started: list[Launch] = []

    def start(compose: str, *extra: str) -> Launch:
        started.append(Launch(compose, tmp_path / "runs", *extra))
        return started[-1]

    yield start
    for item in started:
        item.close()
