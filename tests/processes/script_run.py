"""Running a measuring script of tests/processes as a user would, for its tests: a real
subprocess, its JSON line read, or its refusal of bad input checked."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path


def figures(script: Path, *args: str, timeout: float = 120) -> dict:
    """The JSON line ``script args`` prints last, once it exited 0."""
    done = subprocess.run([sys.executable, str(script), *args], capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.splitlines()[-1])


def refusal(script: Path, *args: str) -> str:
    """What ``script args`` said on stderr in refusing them: exit 2, nothing on stdout."""
    done = subprocess.run([sys.executable, str(script), *args], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and done.stdout == "", (done.returncode, done.stdout[-500:], done.stderr[-500:])
    return done.stderr
