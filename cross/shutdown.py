"""Turning SIGINT and SIGTERM into a request to stop, which loops check between steps.

A process that owns a zenoh session must leave through its ``with`` block so the session
closes; a signal therefore only sets :attr:`Shutdown.requested`, and the loop returns.

A child of ``cross launch`` (``CROSS_MANAGER_PID`` in its environment) also stops when its
manager is gone, even if the manager was killed and could not stop it: no orphan outlives a launch.
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Callable

PARENT_CHECK_S = 0.5


class Shutdown:
    """A stop request, set by SIGINT/SIGTERM once :meth:`install` ran, or by :meth:`request`."""

    def __init__(self) -> None:
        self.requested = threading.Event()
        self.signal: int | None = None
        self._wakes: list[Callable[[], None]] = []

    def install(self) -> "Shutdown":
        """Route SIGINT and SIGTERM to this request (main thread only), and watch the manager
        named by ``CROSS_MANAGER_PID`` if any; returns self."""
        signal.signal(signal.SIGINT, self._on_signal)
        signal.signal(signal.SIGTERM, self._on_signal)
        manager = os.environ.get("CROSS_MANAGER_PID", "")
        if manager.isdigit():
            threading.Thread(target=self._watch_parent, args=(int(manager),), daemon=True).start()
        return self

    def _watch_parent(self, manager_pid: int) -> None:
        # Once the manager dies, this process is re-parented and getppid() changes.
        while not self.requested.wait(PARENT_CHECK_S):
            if os.getppid() != manager_pid:
                self.request()

    def on_request(self, wake: Callable[[], None]) -> None:
        """Also call ``wake`` when a stop is requested (at once if it already was).

        For a loop that waits in ``queue.SimpleQueue.get(timeout=...)``: on CPython 3.11, a signal
        that interrupts that wait near its end can leave it waiting with no timeout at all (the
        remaining time it recomputes is negative, which means forever), so the loop would never
        look at the request again; a ``put`` from ``wake`` ends the wait. ``wake`` may run inside
        the signal handler, so it must be reentrant, as ``SimpleQueue.put`` is.
        """
        self._wakes.append(wake)
        if self:
            wake()

    def request(self) -> None:
        """Ask every loop watching this request to stop."""
        self.requested.set()
        for wake in self._wakes:
            wake()

    def wait(self, timeout_s: float) -> bool:
        """Sleep up to ``timeout_s`` or until a stop is requested; True if it was."""
        return self.requested.wait(timeout_s)

    def __bool__(self) -> bool:
        return self.requested.is_set()

    def _on_signal(self, signum: int, _frame: object) -> None:
        self.signal = signum
        self.request()
