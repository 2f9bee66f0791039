"""The team network of namespaces: explicit zenoh endpoints between hosts, a cut link, teardown."""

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

from netns_harness import namespaces_of

CROSS_TESTS = Path(__file__).resolve().parents[1] / "cross"
PORT = 7447  # each host has a network stack of its own: no other test can hold this port there


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(CROSS_TESTS), "CROSS_ZENOH_CONNECT": "", "PYTHONUNBUFFERED": "1"}


def _ticker(net, host: str) -> subprocess.Popen:
    """A ticker role in ``host``'s namespace, its session a router on the host's own address."""
    argv = [sys.executable, "-m", "cross_roles", "--team", "blue", "--robot", "1", "--params-json",
            '{"role": "ticker", "hz": 20}', "--zenoh-mode", "router",
            "--zenoh-listen", f"tcp/{net.address(host)}:{PORT}"]
    return subprocess.Popen(net.command(host, argv), env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def _echo(net, host: str, target: str, *extra: str) -> subprocess.Popen:
    argv = [sys.executable, "-m", "cross.cli", "echo", "cross/blue/1/ticker/odometry", "--json",
            "--zenoh-connect", f"tcp/{target}:{PORT}", *extra]
    return subprocess.Popen(net.command(host, argv), env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_listening(net, host: str, address: str) -> bool:
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        if net.can_connect(host, address, PORT):
            return True
        time.sleep(0.1)
    return False


def test_two_hosts_talk_over_explicit_endpoints_and_the_network_stays_inside(team_network):
    net = team_network(1)
    ticker = _ticker(net, "robot1")
    assert _wait_listening(net, "sim", net.address("robot1")), "the robot's router never listened"
    echo = _echo(net, "sim", net.address("robot1"), "--count", "3")
    out, err = echo.communicate(timeout=30)
    assert echo.returncode == 0, err
    lines = [json.loads(line) for line in out.splitlines()]
    assert len(lines) == 3 and all(line["key"] == "cross/blue/1/ticker/odometry" for line in lines)
    # a host's only route is the team subnet: nothing it sends can leave the team network
    for host in net.hosts:
        routes = subprocess.run(["ip", "-n", net.namespace(host), "route"], capture_output=True, text=True,
                                check=True, timeout=10).stdout.split("\n")
        assert [r.split()[0] for r in routes if r.strip()] == ["10.77.0.0/24"]
    ticker.kill()
    ticker.wait(10)


@pytest.mark.slow
def test_a_cut_link_stops_the_traffic_and_it_resumes_within_3_s_of_the_link_back(team_network):
    net = team_network(1)
    ticker = _ticker(net, "robot1")
    assert _wait_listening(net, "sim", net.address("robot1"))
    echo = _echo(net, "sim", net.address("robot1"))
    arrivals: deque[float] = deque()
    threading.Thread(target=lambda: [arrivals.append(time.monotonic()) for _ in echo.stdout], daemon=True).start()
    deadline = time.monotonic() + 20
    while len(arrivals) < 10 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert len(arrivals) >= 10, "no traffic before the cut"
    net.link("robot1", up=False)
    cut_at = time.monotonic()
    time.sleep(3.0)
    during = [t for t in arrivals if t > cut_at + 0.2]
    assert during == [], f"{len(during)} messages crossed a cut link"
    net.link("robot1", up=True)
    back_at = time.monotonic()
    while not [t for t in arrivals if t > back_at] and time.monotonic() < back_at + 10:
        time.sleep(0.02)
    resumed = [t for t in arrivals if t > back_at]
    assert resumed, "the traffic never came back"
    assert resumed[0] - back_at < 3.0, f"resumed {resumed[0] - back_at:.2f} s after the link came back"
    echo.kill()
    ticker.kill()
    echo.wait(10)
    ticker.wait(10)


def test_closing_the_network_kills_what_runs_inside_and_deletes_every_namespace(team_network):
    net = team_network(2)
    assert len(namespaces_of(net.tag)) == 4  # switch, sim, robot1, robot2
    sleeper = subprocess.Popen(net.command("robot2", ["sleep", "60"]))
    net.close()
    assert sleeper.wait(10) != 0
    assert namespaces_of(net.tag) == []
    net.close()  # a second close is harmless
