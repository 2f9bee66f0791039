"""Running ``cross launch`` as a child and listening to it: the one launch-and-probe helper.

``with launch(compose, sets) as running:`` starts ``python -m cross.cli launch COMPOSE --json
--set ...`` with its hub on a free loopback port, in a process group of its own, and yields a
:class:`Launch`: the manager's process, its hub, and (``probe=True``) a zenoh client session
joined to that hub. However the block is left, the probe is closed and whatever still runs is
stopped: the stop signal to the manager (which stops its roles in reverse order), then SIGKILL to
its group when it outlives the grace period.

Fork safety: the child is started by :mod:`subprocess`, which forks and execs in C with no Python
code between (no ``preexec_fn`` is ever passed), so starting a launch while the caller already
has a zenoh session open is safe; the probe itself is opened only after the child exists.
Sessions come from :func:`cross.session.open_session` (multicast scouting off), and the callers'
subscriber callbacks only hand samples off to a queue.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import zenoh

from cross import tls
from cross.config import ConfigError, SessionConfig, free_port
from cross.session import open_session

JOIN_TIMEOUT_S = 30.0  # how long the probe retries while the manager's hub comes up
STOP_WAIT_S = 20.0  # a stopped launch gets this long to leave cleanly before it is killed


def launch_command(compose: Path | str, hub: str, sets: Sequence[str] = (), *, single_process: bool = False,
                   connect: Sequence[str] = (), checked: bool = False) -> list[str]:
    """The ``cross launch`` command line of ``compose`` with its hub listening on ``hub`` (and
    linking to ``connect``), then the ``--set`` overrides ``sets`` in order; ``checked``: the
    caller ran the preflight's parameter checks on this launch already."""
    command = [sys.executable, "-m", "cross.cli", "launch", str(compose), "--json",
               "--set", f"zenoh.listen={json.dumps([hub])}"]
    if connect:
        command += ["--set", f"zenoh.connect={json.dumps(list(connect))}"]
    for item in sets:
        command += ["--set", item]
    return command + (["--single-process"] if single_process else []) + (["--checked"] if checked else [])


def results_of(stdout: str) -> list[dict]:
    """The trial results a launch printed: its JSON lines (pybullet prints its build time on
    stdout too)."""
    return [json.loads(line) for line in stdout.splitlines() if line.startswith("{")]


@dataclass
class Finished:
    """A launch that ended: its exit code, the trial results it printed, its stderr (when it was
    piped), its wall time."""

    returncode: int
    results: list[dict]
    stderr: str
    wall_s: float


def stop_process(proc: subprocess.Popen, sig: int, wait_s: float, whole_group: bool = False) -> None:
    """Send ``sig`` to ``proc`` (or to its whole process group); SIGKILL the group if it is still
    there after ``wait_s``. Does nothing once it has ended."""
    if proc.poll() is not None:
        return
    with contextlib.suppress(ProcessLookupError):
        if whole_group:
            os.killpg(proc.pid, sig)
        else:
            proc.send_signal(sig)
    try:
        proc.wait(timeout=wait_s)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


@dataclass
class Launch:
    """A running launch: the manager's process, its hub, and the probe session on that hub."""

    proc: subprocess.Popen
    hub: str
    port: int
    command: list[str]
    started: float  # time.monotonic() when the process was started
    session: zenoh.Session | None = None

    @property
    def ended(self) -> bool:
        return self.proc.poll() is not None

    def stop(self, sig: int = signal.SIGINT, wait_s: float = STOP_WAIT_S) -> None:
        """Ask the manager to stop with ``sig``; SIGKILL its group if it is still there after
        ``wait_s``. Does nothing once it has ended."""
        stop_process(self.proc, sig, wait_s)

    def finish(self, timeout_s: float) -> Finished:
        """Wait for the launch to end by itself, at most ``timeout_s`` after it started (and at
        least a second more); past that it is stopped with SIGTERM. Needs stdout piped."""
        try:
            stdout, stderr = self.proc.communicate(timeout=max(1.0, timeout_s - (time.monotonic() - self.started)))
        except subprocess.TimeoutExpired:
            self.proc.terminate()  # the manager stops its children on SIGTERM
            stdout, stderr = self.proc.communicate(timeout=60)
        return Finished(self.proc.returncode, results_of(stdout or ""), stderr or "", time.monotonic() - self.started)


def _join(stack: contextlib.ExitStack, running: Launch, timeout_s: float, credentials: str,
          over_tls: bool) -> zenoh.Session:
    """A client session on the launch's hub (presenting ``credentials`` to a secure one, over
    TLS when the launch's links are), retried while the manager starts listening."""
    deadline = time.monotonic() + timeout_s
    hub = tls.as_tls([running.hub]) if over_tls else [running.hub]
    while True:
        try:
            return stack.enter_context(open_session(SessionConfig(mode="client", listen=[], connect=hub,
                                                                  credentials=credentials)))
        except ConfigError:  # Unreachable among them: nothing listens there yet
            if time.monotonic() > deadline or running.ended:
                raise
            time.sleep(0.1)


@contextlib.contextmanager
def launch(compose: Path | str, sets: Sequence[str] = (), *, single_process: bool = False, probe: bool = True,
           port: int | None = None, connect: Sequence[str] = (), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
           env: Mapping[str, str] | None = None, stop_signal: int = signal.SIGINT,
           stop_wait_s: float = STOP_WAIT_S, join_timeout_s: float = JOIN_TIMEOUT_S,
           credentials: str = "", over_tls: bool = False, checked: bool = False) -> Iterator[Launch]:
    """``cross launch compose`` with the overrides ``sets``, its hub on ``port`` (default: a free
    one); see the module's docstring. ``connect``: endpoints of the caller's own listening
    sessions for the hub to link to (they hear the launch from its first message, with no probe
    needed). ``stdout``/``stderr``/``env`` are passed to :class:`subprocess.Popen` (text mode).
    ``credentials``: what the probe presents to a secure launch's hub (the observer's);
    ``over_tls``: the launch's links are TLS (``zenoh.tls``), so the probe joins over TLS too;
    ``checked``: the caller ran the manager's parameter checks on this launch already."""
    port = port or free_port()
    hub = f"tcp/127.0.0.1:{port}"
    command = launch_command(compose, hub, sets, single_process=single_process, connect=connect, checked=checked)
    proc = subprocess.Popen(command, stdout=stdout, stderr=stderr, text=True, start_new_session=True,
                            env=None if env is None else dict(env))
    running = Launch(proc, hub, port, command, time.monotonic())
    try:
        with contextlib.ExitStack() as stack:
            if probe:
                running.session = _join(stack, running, join_timeout_s, credentials, over_tls)
            yield running
    finally:
        running.stop(stop_signal, stop_wait_s)
