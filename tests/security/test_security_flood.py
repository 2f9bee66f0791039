"""A flood of valid camera messages on an open network (issue: 20,000 in 10 s stalled lockstep,
localization was killed as hung, and trial 0 changed). Real launches, a real flooding session
that replays the simulator's own camera messages for blue/1 as fast as it is asked to."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from cross.config import SessionConfig, free_port
from cross.session import open_session

ROOT = Path(__file__).resolve().parents[2]
MATCH = ROOT / "compose" / "match.toml"
CAMERA = "cross/sim/blue/1/camera"
FLOOD, FLOOD_S = 20_000, 10.0
WATCH_PAUSE_S = 0.5


def _launch(port: int, folder: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "cross.cli", "launch", str(MATCH), "--json", "--set", "trials=2",
                             "--set", f'zenoh.listen=["tcp/127.0.0.1:{port}"]', "--set", f'run.folder="{folder}"'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)


def _outcomes(proc: subprocess.Popen) -> tuple[list[tuple], str]:
    out, err = proc.communicate(timeout=400)
    assert proc.returncode == 0, err[-2000:]
    return [(r["trial"], r["outcome"], r["t_outcome_s"], r["deadline_misses"])
            for r in map(json.loads, (line for line in out.splitlines() if line.startswith("{")))], err


def _vision_refusals(port: int) -> int:
    done = subprocess.run([sys.executable, "-m", "cross.cli", "status", "--json", "--zenoh-connect",
                           f"tcp/127.0.0.1:{port}"], capture_output=True, text=True, timeout=60, cwd=ROOT)
    if done.returncode != 0:  # the launch has ended
        return 0
    statuses = json.loads(done.stdout)
    return sum(p["decode_errors"] for s in statuses for p in s["processes"] if p["name"] == "blue-1-vision")


def _hub_up(port: int, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with socket.socket() as probe:
            if probe.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.1)
    raise AssertionError(f"no hub listened on port {port}")


def _flood(port: int) -> tuple[int, float]:
    """Replay the newest camera message of blue/1, FLOOD times over FLOOD_S; how many were sent,
    and when the first was (monotonic)."""
    _hub_up(port)
    latest: list[tuple[bytes, object]] = []
    with open_session(SessionConfig(mode="client", listen=[], connect=[f"tcp/127.0.0.1:{port}"])) as session:
        session.declare_subscriber(CAMERA, lambda s: latest.append((s.payload.to_bytes(), s.encoding)))
        publisher = session.declare_publisher(CAMERA)
        deadline = time.monotonic() + 120
        while len(latest) < 40 and time.monotonic() < deadline:  # into trial 0's play
            time.sleep(0.01)
        assert latest, "the launch never played"
        start, sent = time.monotonic(), 0
        while sent < FLOOD and time.monotonic() < start + 3 * FLOOD_S:
            payload, encoding = latest[-1]
            publisher.put(payload, encoding=encoding)
            sent += 1
            time.sleep(max(0.0, start + sent * FLOOD_S / FLOOD - time.monotonic()))
    return sent, start


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_a_flood_of_replayed_camera_messages_changes_no_trial_kills_nothing_and_is_counted(tmp_path):
    reference, _ = _outcomes(_launch(free_port(), tmp_path / "reference"))
    port = free_port()
    flooded = _launch(port, tmp_path / "flooded")
    refused: list[tuple[float, int]] = []  # (when, the count then)
    flooding = threading.Event()
    flooding.set()

    def watch() -> None:  # the counts while the launch still runs (it may end before the flood does)
        while flooding.is_set():
            count = _vision_refusals(port)
            refused.append((time.monotonic(), count))
            # each count is a new process (`cross status`, 0.19 CPU-s every 0.6 s): back to back
            # they keep a third of a core busy, load of the test's own on a 2-core machine where
            # a flooded launch once missed a tick's deadline
            time.sleep(WATCH_PAUSE_S)

    _hub_up(port)
    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    sent, started = _flood(port)
    flooding.clear()
    watcher.join(60)
    outcomes, log = _outcomes(flooded)
    assert sent == FLOOD
    assert outcomes == reference and all(misses == 0 for *_, misses in outcomes), (outcomes, reference)
    assert "killing it" not in log and "restarting" not in log, log[-2000:]
    # The last count the launch gave, against the replays sent by then (the flood goes on at an
    # even rate, and on a fast machine the launch ends before it does): most of them refused.
    at, count = max(((at, count) for at, count in refused if count > 0), default=(started, 0))
    by_then = min(sent, (at - started) * FLOOD / FLOOD_S)
    assert by_then > FLOOD / 10, f"the launch counted no refusals past the flood's first tenth: {refused}"
    assert count > by_then / 2, f"the vision role counted {count} refusals of {by_then:.0f} replays by then"
