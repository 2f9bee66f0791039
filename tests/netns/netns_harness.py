"""A small team network of Linux network namespaces, for tests (root only).

One namespace per host (the simulator host ``sim`` and one per robot), and one more, the
*switch*, that holds a Linux bridge: each host's ``eth0`` is one end of a veth pair whose other
end is a port of the bridge. Addresses are in ``10.77.0.0/24`` (``sim`` is ``10.77.0.1``, robot
hosts ``10.77.0.11`` and up), which exists only inside these namespaces; the root namespace and
its interfaces are never touched, so every test network is isolated from the machine's and from
the other tests' (each has its own switch). :meth:`TeamNetwork.close` deletes every namespace
(which deletes their links too) after killing what runs inside, and is safe to call twice;
namespaces left by a test process that died are removed by the next :class:`TeamNetwork`.
"""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
from collections.abc import Callable, Iterator

import pytest
from collections.abc import Sequence

PREFIX = "qcbrt"
SUBNET = "10.77.0"
SIM_ADDRESS = f"{SUBNET}.1"
_counter = itertools.count()


class NetnsUnavailable(RuntimeError):
    """This machine does not let us create network namespaces (not root, or no support)."""


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=check, timeout=20)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _kill_inside(namespace: str) -> None:
    done = _ip("netns", "pids", namespace, check=False)
    for pid in done.stdout.split():
        try:
            os.kill(int(pid), signal.SIGKILL)
        except ProcessLookupError:
            pass


def remove_stale() -> None:
    """Delete the namespaces of test processes that are gone (their pid is in the name)."""
    done = _ip("netns", "list", check=False)
    for line in done.stdout.splitlines():
        name = line.split()[0] if line.split() else ""
        if name.startswith(PREFIX) and "-" in name:
            owner = name[len(PREFIX):].split("-")[0]
            if owner.isdigit() and not _alive(int(owner)):
                _kill_inside(name)
                _ip("netns", "del", name, check=False)


class TeamNetwork:
    """Hosts ``sim`` and ``robot1..robotN`` joined by a bridge. Use as a context manager.

    ``address(host)`` is a host's address, ``command(host, argv)`` an argv that runs inside its
    namespace, ``link(host, up)`` cuts or restores its link (``ip link set eth0 down/up``).
    """

    def __init__(self, robots: int) -> None:
        remove_stale()
        self.tag = f"{os.getpid()}-{next(_counter)}"
        self.hosts = ["sim", *[f"robot{i}" for i in range(1, robots + 1)]]
        self.switch = f"{PREFIX}{self.tag}-sw"
        self.namespaces: list[str] = []
        try:
            self._build()
        except subprocess.CalledProcessError as exc:
            self.close()
            raise NetnsUnavailable(f"`{' '.join(exc.cmd)}` failed: {exc.stderr.strip()}") from None
        except BaseException:
            self.close()
            raise

    def namespace(self, host: str) -> str:
        return f"{PREFIX}{self.tag}-{host}"

    def address(self, host: str) -> str:
        index = self.hosts.index(host)
        return SIM_ADDRESS if index == 0 else f"{SUBNET}.{10 + index}"

    def _add_namespace(self, name: str) -> None:
        _ip("netns", "add", name)
        self.namespaces.append(name)
        _ip("-n", name, "link", "set", "lo", "up")

    def _build(self) -> None:
        self._add_namespace(self.switch)
        _ip("-n", self.switch, "link", "add", "br0", "type", "bridge")
        _ip("-n", self.switch, "link", "set", "br0", "up")
        for index, host in enumerate(self.hosts):
            ns = self.namespace(host)
            self._add_namespace(ns)
            port = f"port{index}"
            _ip("-n", self.switch, "link", "add", port, "type", "veth", "peer", "name", "eth0", "netns", ns)
            _ip("-n", self.switch, "link", "set", port, "master", "br0")
            _ip("-n", self.switch, "link", "set", port, "up")
            _ip("-n", ns, "addr", "add", f"{self.address(host)}/24", "dev", "eth0")
            _ip("-n", ns, "link", "set", "eth0", "up")

    def command(self, host: str, argv: Sequence[str]) -> list[str]:
        """``argv`` run inside ``host``'s namespace."""
        return ["ip", "netns", "exec", self.namespace(host), *argv]

    def can_connect(self, host: str, address: str, port: int, timeout_s: float = 0.5) -> bool:
        """Whether a TCP connection from ``host`` to ``address:port`` is accepted now."""
        probe = (f"import socket; socket.create_connection(({address!r}, {port}), {timeout_s}).close()")
        done = subprocess.run(self.command(host, [sys.executable, "-c", probe]), capture_output=True,
                              timeout=timeout_s + 20)
        return done.returncode == 0

    def link(self, host: str, up: bool) -> None:
        """Bring ``host``'s link to the bridge up or down (a cable pulled, a radio gone)."""
        _ip("-n", self.namespace(host), "link", "set", "eth0", "up" if up else "down")

    def close(self) -> None:
        """Kill what runs in the namespaces and delete them (safe to call again)."""
        for name in reversed(self.namespaces):
            _kill_inside(name)
            _ip("netns", "del", name, check=False)
        self.namespaces = []

    def __enter__(self) -> TeamNetwork:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def namespaces_of(tag: str) -> list[str]:
    """The namespaces whose name holds ``tag`` (to check that a network was torn down)."""
    return [line.split()[0] for line in _ip("netns", "list", check=False).stdout.splitlines()
            if line.split() and tag in line.split()[0]]


@pytest.fixture
def team_network() -> Iterator[Callable[[int], TeamNetwork]]:
    """Makes TeamNetworks of N robot hosts (plus the simulator host), all closed at the end; skips
    the test, saying why, where namespaces cannot be created."""
    made: list[TeamNetwork] = []

    def make(robots: int) -> TeamNetwork:
        try:
            made.append(TeamNetwork(robots))
        except NetnsUnavailable as exc:
            pytest.skip(f"network namespaces cannot be created here: {exc}")
        return made[-1]

    yield make
    for network in made:
        network.close()
