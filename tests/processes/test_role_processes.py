"""The six roles as real processes over zenoh, playing the real PyBullet bridge in lockstep."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import pytest

from cross.config import free_port

ROLES = ("vision", "localization", "decision", "planning", "control", "communication")


@pytest.mark.slow
def test_one_reactive_robot_scores_into_an_empty_goal_with_every_role_in_its_own_process(tmp_path) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    params = json.dumps({"strategy": "reactive", "team_robots": [1], "mode": "lockstep"})
    roles = []
    try:
        for role in ROLES:
            log = open(tmp_path / f"{role}.log", "w")
            roles.append(subprocess.Popen(
                [sys.executable, "-m", f"processes.{role}", "--team", "blue", "--robot", "1",
                 "--params-json", params, "--zenoh-connect", endpoint, "--zenoh-listen", "tcp/127.0.0.1:0"],
                stdout=log, stderr=subprocess.STDOUT, start_new_session=True))
        bridge = subprocess.run(
            [sys.executable, "-m", "sim_bridge.bridge", "--scenario", "midfield", "--seed", "3",
             "--absent", "blue/2", "--absent", "red/1", "--absent", "red/2", "--zenoh-listen", endpoint,
             "--startup-timeout-s", "60"],
            capture_output=True, text=True, timeout=240)
    finally:
        for proc in roles:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGTERM)
        exits = [proc.wait(timeout=30) for proc in roles]
    assert bridge.returncode == 0, bridge.stderr[-2000:]
    # pybullet prints its build time on stdout too: the result is the JSON line
    (result,) = [json.loads(line) for line in bridge.stdout.splitlines() if line.startswith("{")]
    assert result["outcome"] == "goal", result
    assert exits == [0] * len(ROLES)  # every role shut down cleanly on SIGTERM
    for role in ROLES:
        assert "Traceback" not in (tmp_path / f"{role}.log").read_text()
