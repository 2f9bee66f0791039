"""A stop request reaches a loop however it waits: through the flag, and through its wake-ups."""

from __future__ import annotations

import queue
import signal
import subprocess
import sys

from cross.shutdown import Shutdown
from cross_harness import child_env

# Waits in SimpleQueue.get() with no timeout at all: only a wake-up can end it (CPython 3.11 can
# leave a get(timeout=...) interrupted by a signal in exactly this state).
_WAITER = ("import queue; from cross.shutdown import Shutdown; stop = Shutdown().install(); "
           "inbox = queue.SimpleQueue(); stop.on_request(lambda: inbox.put('woken')); "
           "print('waiting', flush=True); print(inbox.get(), stop.signal, flush=True)")


def test_sigterm_wakes_a_loop_blocked_in_its_inbox():
    proc = subprocess.Popen([sys.executable, "-c", _WAITER], stdout=subprocess.PIPE, text=True, env=child_env())
    try:
        assert proc.stdout.readline().strip() == "waiting"
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=10)
    finally:
        proc.kill()
    assert proc.returncode == 0 and out.strip() == f"woken {int(signal.SIGTERM)}"


def test_a_wake_registered_after_the_request_runs_at_once_and_each_runs_per_request():
    stop, inbox = Shutdown(), queue.SimpleQueue()
    stop.on_request(lambda: inbox.put("first"))
    stop.request()
    stop.on_request(lambda: inbox.put("late"))
    assert stop and [inbox.get_nowait(), inbox.get_nowait()] == ["first", "late"] and inbox.empty()
