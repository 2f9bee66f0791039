"""The Makefile's choice of interpreter for .venv (docs/performance.md, "The interpreter"): the
distribution's python3 where it is 3.11 or newer and can make a venv, else python3 on the PATH,
and a venv built anew, never patched, when the interpreter named by its stamp is another.

Each test asks real `make -n` (print, do not run) what `make install` would do for a venv in a
temporary folder, so nothing is installed and the checkout's own .venv is not touched.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from deploy_files import ROOT

WANTED = os.path.realpath(sys.executable)  # what the Makefile's WANTED is for PYTHON=sys.executable


# What a make that runs these tests (`make test PYTHON=...`) or the caller's environment would
# hand down and set the variables under test with.
_INHERITED = ("PYTHON", "SYSTEM_PYTHON", "VENV", "MAKEFLAGS", "MFLAGS", "MAKELEVEL")


def _would_run(venv: Path, **variables: str) -> list[str]:
    """The commands `make install` would run for ``venv``, with these make variables."""
    args = ["make", "--no-print-directory", "-n", "-C", str(ROOT), "install", f"VENV={venv}"]
    env = {name: value for name, value in os.environ.items() if name not in _INHERITED}
    done = subprocess.run(args + [f"{name}={value}" for name, value in variables.items()],
                          capture_output=True, text=True, timeout=60, check=True, env=env)
    return done.stdout.splitlines()


def _script(path: Path, text: str) -> str:
    path.write_text(f"#!/bin/sh\n{text}\n")
    path.chmod(0o755)
    return str(path)


def test_the_distributions_python_is_chosen_when_it_can_make_a_venv(tmp_path):
    # sys.executable stands for the distribution's python3: 3.11 or newer, with ensurepip
    commands = _would_run(tmp_path / "venv", SYSTEM_PYTHON=sys.executable)
    assert commands[0] == f"{sys.executable} -m venv --clear {tmp_path / 'venv'}"


def test_python3_on_the_path_is_chosen_otherwise(tmp_path):
    too_old = _script(tmp_path / "python-too-old", "exit 1")  # what the probe sees of a 3.10 or no ensurepip
    for system in (str(tmp_path / "missing"), too_old):
        commands = _would_run(tmp_path / "venv", SYSTEM_PYTHON=system)
        assert commands[0] == f"python3 -m venv --clear {tmp_path / 'venv'}", system


def _venv_stamped(tmp_path: Path, interpreter: str, seconds_after_pyproject: float) -> Path:
    """A venv folder whose stamp names ``interpreter``, dated this long after pyproject.toml."""
    venv = tmp_path / "venv"
    venv.mkdir(exist_ok=True)
    stamp = venv / ".installed-stamp"
    stamp.write_text(interpreter + "\n" if interpreter else "")
    when = os.stat(ROOT / "pyproject.toml").st_mtime + seconds_after_pyproject
    os.utime(stamp, (when, when))
    return venv


def test_a_venv_of_the_same_interpreter_is_kept_and_one_of_another_built_anew(tmp_path):
    venv = _venv_stamped(tmp_path, WANTED, 10)
    kept = _would_run(venv, PYTHON=sys.executable)
    assert not any(" -m venv" in c or " pip " in c for c in kept), kept

    for other in ("/usr/local/bin/python3.99", ""):  # another interpreter, or a venv from before stamps named one
        venv = _venv_stamped(tmp_path, other, 10)
        commands = _would_run(venv, PYTHON=sys.executable)
        assert commands[0] == f"{sys.executable} -m venv --clear {venv}", other
        assert commands[-1] == f"echo '{WANTED}' > {venv / '.installed-stamp'}"


def test_a_changed_pyproject_updates_the_venv_in_place(tmp_path):
    venv = _venv_stamped(tmp_path, WANTED, -10)  # older than pyproject.toml
    commands = _would_run(venv, PYTHON=sys.executable)
    assert commands[0].split() == [sys.executable, "-m", "venv", str(venv)]  # no --clear
