"""Per-robot deployment in network namespaces: the simulator host and one host per robot, each
robot's stack (compose/robot.toml) under its own manager, joined over a bridge with explicit
endpoints. A match runs to completion through a robot's link cut for 10 s (the other elects
itself coordinator within 3 s, the robot rejoins within 3 s of the link coming back), and with
100 ms delay and 20 % loss on the other robot's link through the relay."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from collections import deque
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SIM_HOST = ROOT / "tests" / "faults" / "data" / "sim_host.toml"
ROBOT = ROOT / "compose" / "robot.toml"
HUB_PORT = 7447  # each host has its own network stack: no other test can hold this port there
RELAY_PORT = 17447


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONUNBUFFERED": "1"}


def _lines(proc: subprocess.Popen, into: deque) -> None:
    """Hand every stdout line of ``proc`` to ``into`` with its arrival time (a reader thread)."""
    def read() -> None:
        for line in proc.stdout:
            into.append((time.monotonic(), line))

    threading.Thread(target=read, daemon=True).start()


class TeamStates:
    """The team channel as the simulator host hears it: (time, robot, coordinator) per message."""

    def __init__(self) -> None:
        self.raw: deque = deque()

    def seen(self) -> list[tuple[float, int, int]]:
        states = []
        for at, line in list(self.raw):
            if line.startswith("{"):
                msg = json.loads(line)["message"]
                states.append((at, msg["robot"], msg["coordinator"]))
        return states

    def last_from(self, robot: int) -> tuple[float, int, int] | None:
        mine = [s for s in self.seen() if s[1] == robot]
        return mine[-1] if mine else None


def _wait(predicate, timeout_s: float, every_s: float = 0.05):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if value := predicate():
            return value
        time.sleep(every_s)
    return None


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_a_match_across_namespaces_survives_a_cut_link_and_a_lossy_one(team_network, tmp_path):
    net = team_network(2)
    hub = f"tcp/{net.address('sim')}:{HUB_PORT}"
    started: list[subprocess.Popen] = []

    def start(host: str, argv: list[str], **kwargs) -> subprocess.Popen:
        kwargs.setdefault("stdout", subprocess.PIPE)
        proc = subprocess.Popen(net.command(host, argv), env=_env(), text=True, stderr=open(tmp_path / f"{host}-{len(started)}.err", "w"), **kwargs)
        started.append(proc)
        return proc

    try:
        sim = start("sim", [sys.executable, "-m", "cross.cli", "launch", str(SIM_HOST), "--set", "trials=2",
                            "--set", f'run.folder="{tmp_path / "sim"}"'])
        results: deque = deque()
        _lines(sim, results)
        assert _wait(lambda: net.can_connect("robot1", net.address("sim"), HUB_PORT), 60), "the team hub never listened"
        relay = start("robot2", [sys.executable, "-m", "cross.netproxy", "--listen", f"127.0.0.1:{RELAY_PORT}",
                                 "--to", f"{net.address('sim')}:{HUB_PORT}", "--delay-ms", "100", "--loss", "0.2",
                                 "--seed", "5"])
        assert json.loads(relay.stdout.readline())["listening"]
        for robot, connect in ((1, hub), (2, f"tcp/127.0.0.1:{RELAY_PORT}")):
            start(f"robot{robot}", [
                sys.executable, "-m", "cross.cli", "launch", str(ROBOT), "--set", f"run.name=blue-{robot}",
                "--set", f"robots.blue.robots=[{robot}]", "--set", f'zenoh.connect=["{connect}"]',
                "--set", f'run.folder="{tmp_path / f"robot{robot}"}"'], stdout=subprocess.DEVNULL)
        team = TeamStates()
        echo = start("sim", [sys.executable, "-m", "cross.cli", "echo", "cross/blue/*/communication/team",
                             "--json", "--zenoh-connect", hub])
        _lines(echo, team.raw)
        assert _wait(lambda: team.last_from(1) and team.last_from(2), 120), "the robots never played"
        # both agree on a coordinator: cut that robot's link
        agreed = _wait(lambda: (a := team.last_from(1)) and (b := team.last_from(2)) and a[2] == b[2] and a[2] > 0 and a[2], 60)
        assert agreed, f"no agreed coordinator: {team.seen()[-4:]}"
        cut, other = agreed, 3 - agreed
        net.link(f"robot{cut}", up=False)
        cut_at = time.monotonic()
        took_over = _wait(lambda: (s := team.last_from(other)) and s[0] > cut_at and s[2] == other and s[0], 10, 0.02)
        time.sleep(max(0.0, cut_at + 10.0 - time.monotonic()))
        net.link(f"robot{cut}", up=True)
        back_at = time.monotonic()
        rejoined = _wait(lambda: (s := team.last_from(cut)) and s[0] > back_at and s[0], 15, 0.02)
        assert took_over, "the other robot never became coordinator"
        assert took_over - cut_at < 3.0, f"new coordinator after {took_over - cut_at:.2f} s"
        assert rejoined, "the cut robot never rejoined"
        assert rejoined - back_at < 3.0, f"rejoined {rejoined - back_at:.2f} s after the link came back"
        # the match completes: the sim host's launch ends with its trials' results
        sim.wait(timeout=400)
        outcomes = [json.loads(line)["outcome"] for _, line in results if line.startswith("{")]
        assert sim.returncode == 0
        assert len(outcomes) == 2 and all(o in ("goal", "out", "blocked", "timeout") for o in outcomes), outcomes
        # the robot behind the lossy relay played on: its states reached the hub to the end
        last_lossy = team.last_from(2)
        assert last_lossy is not None and last_lossy[0] > back_at
        print(json.dumps({"coordinator_takeover_s": round(took_over - cut_at, 3),
                          "rejoin_s": round(rejoined - back_at, 3), "outcomes": outcomes}))
    finally:
        for proc in reversed(started):
            if proc.poll() is None:
                proc.terminate()
                try:
                    proc.wait(20)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait(10)
