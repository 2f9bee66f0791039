"""Running ``cross launch`` as a real process on a free loopback port, and reading what it left."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import msgspec

from cross.config import free_port
from sim_bridge.recording import read_recording

DATA = Path(__file__).parent / "data"


@dataclass
class Launch:
    """A finished launch: its exit code, the trial results it printed, its stderr, its wall time."""

    returncode: int
    results: list[dict]
    stderr: str
    wall_s: float


def launch_command(compose: Path, port: int, run_folder: Path, *sets: str,
                   single_process: bool = False) -> list[str]:
    """The ``cross launch`` command line of ``compose`` with its hub on ``port``."""
    command = [sys.executable, "-m", "cross.cli", "launch", str(compose), "--json",
               "--set", f'zenoh.listen=["tcp/127.0.0.1:{port}"]', "--set", f'run.folder="{run_folder}"']
    for item in sets:
        command += ["--set", item]
    if single_process:
        command.append("--single-process")
    return command


def finish(proc: subprocess.Popen, started: float, timeout_s: float) -> Launch:
    """Wait for a launch started at ``started`` (monotonic), at most ``timeout_s`` in all."""
    try:
        stdout, stderr = proc.communicate(timeout=max(1.0, timeout_s - (time.monotonic() - started)))
    except subprocess.TimeoutExpired:
        proc.terminate()  # the manager stops its children on SIGTERM
        stdout, stderr = proc.communicate(timeout=60)
    # pybullet prints its build time on stdout too: the results are the JSON lines
    results = [json.loads(line) for line in stdout.splitlines() if line.startswith("{")]
    return Launch(proc.returncode, results, stderr, time.monotonic() - started)


def run_launch(compose: Path, tmp_path: Path, *sets: str, single_process: bool = False,
               timeout_s: float = 150.0) -> Launch:
    """Run ``compose`` to its end on a free port, its run folder under ``tmp_path``."""
    command = launch_command(compose, free_port(), tmp_path / "runs", *sets, single_process=single_process)
    started = time.monotonic()
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return finish(proc, started, timeout_s)


def truth_digest(recording: Path) -> str:
    """SHA-256 of a truth recording's content: header, every tick's truth and the outcome, without
    the wall-clock stamps (which differ from run to run however deterministic the play is)."""
    record = read_recording(recording)
    digest = hashlib.sha256(msgspec.json.encode(record.header))
    for truth in record.truths:
        truth.stamp_ns = 0
        digest.update(msgspec.json.encode(truth))
    digest.update(msgspec.json.encode(record.outcome))
    return digest.hexdigest()
