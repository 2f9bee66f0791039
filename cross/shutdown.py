"""Turning SIGINT and SIGTERM into a request to stop, which loops check between steps.

A process that owns a zenoh session must leave through its ``with`` block so the session
closes; a signal therefore only sets :attr:`Shutdown.requested`, and the loop returns.
"""

from __future__ import annotations

import signal
import threading


class Shutdown:
    """A stop request, set by SIGINT/SIGTERM once :meth:`install` ran, or by :meth:`request`."""

    def __init__(self) -> None:
        self.requested = threading.Event()
        self.signal: int | None = None

    def install(self) -> "Shutdown":
        """Route SIGINT and SIGTERM to this request (main thread only); returns self."""
        signal.signal(signal.SIGINT, self._on_signal)
        signal.signal(signal.SIGTERM, self._on_signal)
        return self

    def request(self) -> None:
        """Ask every loop watching this request to stop."""
        self.requested.set()

    def wait(self, timeout_s: float) -> bool:
        """Sleep up to ``timeout_s`` or until a stop is requested; True if it was."""
        return self.requested.wait(timeout_s)

    def __bool__(self) -> bool:
        return self.requested.is_set()

    def _on_signal(self, signum: int, _frame: object) -> None:
        self.signal = signum
        self.requested.set()
