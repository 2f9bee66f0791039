"""Keeping stdout for results: zenoh's logger and PyBullet's C code write to file descriptor 1.

The bridge prints its JSON result lines and the bench its figures on stdout, which scripts read;
a stray log line there would break them. So a process takes the real stdout for its results and
points descriptor 1 at stderr; library code that runs in other processes (a test, a notebook)
only moves descriptor 1 aside while PyBullet prints.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator
from typing import TextIO


def take_stdout_for_results() -> TextIO:
    """The process's stdout, for results only; from now on descriptor 1 writes to stderr."""
    sys.stdout.flush()
    results = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)
    return results


@contextlib.contextmanager
def stdout_to_stderr() -> Iterator[None]:
    """Descriptor 1 writes to stderr inside the block."""
    sys.stdout.flush()
    saved = os.dup(1)
    os.dup2(2, 1)
    try:
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
