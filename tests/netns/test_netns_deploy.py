"""The per-robot deployment as docs/deployment.md makes it, across network namespaces: a wheel
built from a fresh clone, installed into a new virtual environment (not the checkout's), runs
the simulator host and two robots with the command lines of their systemd units and the
example environment files, secure. From a fourth host, the laptop, `cross doctor` sees every
robot and role live, names robot 2 when its link is down (and robot 1 still live), sees it back
with the same processes when the link returns, names it again while its stack is stopped with
the signal its unit stops it with (robot 1 untouched), and sees it back once it is started
again; `cross status` shows every process running from the new environment; the match plays a
trial to its end."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "deploy"))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "cross"))
from cross_harness import wait_for  # noqa: E402
from deploy_files import (ETC, INSTALLED_CROSS, SYSTEMD, build_wheel, env_file, exec_start,  # noqa: E402
                          fresh_clone, repack, runtime_dependencies, venv_with)

from cross import compose  # noqa: E402

PORT = 7447
ROBOTS = (1, 2)
LAPTOP = "robot3"
OUTCOMES = {"goal", "out", "blocked", "timeout"}


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


class Doctor:
    """`cross doctor` of the new environment, run on the laptop against the team hub."""

    def __init__(self, net, cross: Path, hub: str, observer: Path, env: dict[str, str], cwd: Path) -> None:
        self.net, self.argv, self.env, self.cwd = net, [str(cross), "doctor", "--connect", hub,
                                                         "--zenoh-credentials", str(observer)], env, cwd

    def __call__(self, *expect: str) -> subprocess.CompletedProcess:
        argv = self.net.command(LAPTOP, [*self.argv, "--expect", ",".join(expect)])
        return subprocess.run(argv, capture_output=True, text=True, timeout=60, env=self.env, cwd=self.cwd)


def _environ(pid: int) -> dict[str, str]:
    pairs = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
    return dict(pair.decode().split("=", 1) for pair in pairs if b"=" in pair)


def live(done: subprocess.CompletedProcess) -> dict[str, set[str]]:
    """The live roles by robot, as doctor lists them."""
    found = {}
    for line in done.stdout.splitlines():
        if line.startswith("live: ") and line.count(": ") == 2:
            _, robot, roles = line.split(": ")
            found[robot] = set(roles.split())
    return found


def problems(done: subprocess.CompletedProcess) -> list[str]:
    return [line for line in done.stdout.splitlines() if line.startswith("problem: ")]


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_a_wheel_from_a_fresh_clone_runs_robots_that_join_a_match_and_doctor_follows_them(team_network, tmp_path):
    net = team_network(3)  # sim, robot1, robot2, and robot3 as the laptop
    hub = f"tcp/{net.address('sim')}:{PORT}"
    clone = fresh_clone(tmp_path / "clone")
    wheels = tmp_path / "wheels"
    wheels.mkdir()
    wheel = build_wheel(clone, wheels)
    for dist in runtime_dependencies():
        repack(dist, wheels)
    venv = tmp_path / "venv"
    cross = venv_with(wheel, venv, wheels)
    work = tmp_path / "work"  # every process runs from here: nothing of the checkout is on its path
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith("CROSS_") and k != "PYTHONPATH"}
    env["PYTHONUNBUFFERED"] = "1"
    creds = tmp_path / "credentials"
    # least privilege: a user per robot and per role of it, which each process presents
    subprocess.run([str(cross), "security", "init", str(creds), "--team", "blue",
                    *[x for robot in ROBOTS for x in ("--robot", f"blue/{robot}")], "--host", net.address("sim")],
                   check=True, capture_output=True, timeout=120, env=env, cwd=work)
    paths = {INSTALLED_CROSS: str(cross), f"{ETC}/robot.toml": str(clone / "compose" / "robot.toml"),
             f"{ETC}/sim_host.toml": str(clone / "compose" / "sim_host.toml"), f"{ETC}/credentials": str(creds)}
    logs = str(tmp_path / "log")
    roles = set(compose.load(clone / "compose" / "robot.toml").robots[0].roles)
    doctor = Doctor(net, cross, hub, creds / "observer.cred", env, work)
    started: list[subprocess.Popen] = []

    def start(host: str, argv: list[str], stdout=subprocess.DEVNULL) -> subprocess.Popen:
        err = open(tmp_path / f"{host}-{len(started)}.err", "w")
        started.append(subprocess.Popen(net.command(host, argv), stdout=stdout, stderr=err, text=True,
                                        env=env, cwd=work))
        return started[-1]

    def start_robot(robot: int) -> subprocess.Popen:
        robot_env = env_file(SYSTEMD / f"robot-blue-{robot}.env")
        assert robot_env["CROSS_HUB"] == hub, "the example environment files fit the test network"
        return start(f"robot{robot}", exec_start(SYSTEMD / "cross-robot@.service", f"blue-{robot}", robot_env,
                                                 paths, logs))

    def all_live() -> subprocess.CompletedProcess | None:
        done = doctor("blue/1", "blue/2")
        return done if done.returncode == 0 and all(live(done).get(f"blue/{r}") == roles for r in ROBOTS) else None

    def all_running() -> subprocess.CompletedProcess | None:
        # a process counts as running once its manager heard its first heartbeat, which can come
        # after its liveliness token has reached the laptop
        done = all_live()
        every = {"manager blue-1: 6 of 6 processes running", "manager blue-2: 6 of 6 processes running",
                 "manager sim-host: 1 of 1 processes running"}
        return done if done is not None and every <= set(done.stdout.splitlines()) else None

    def robot_missing(robot: int) -> subprocess.CompletedProcess | None:
        done = doctor("blue/1", "blue/2")
        return done if any(p.startswith(f"problem: blue/{robot} is not live") for p in problems(done)) else None

    try:
        sim_env = {**env_file(SYSTEMD / "sim.env"), "CROSS_TRIALS": "50"}  # more than the test lasts: it stops the match
        assert sim_env["CROSS_LISTEN"] == hub
        sim = start("sim", exec_start(SYSTEMD / "cross-sim.service", "", sim_env, paths, logs), stdout=subprocess.PIPE)
        results: deque[str] = deque()
        threading.Thread(target=lambda: [results.append(line) for line in sim.stdout], daemon=True).start()
        assert wait_for(lambda: net.can_connect(LAPTOP, net.address("sim"), PORT), 60, 0.2), "the team hub never listened"
        managers = {robot: start_robot(robot) for robot in ROBOTS}

        # every robot and role live, and every process running, seen from the laptop
        done = wait_for(all_running, 150, 0.5)
        assert done is not None, f"never all live and running: {doctor('blue/1', 'blue/2').stdout}"
        assert problems(done) == [] and "live: sim/bridge" in done.stdout.splitlines()

        # cross status from the laptop: every process of each robot runs, from the new environment
        def status(manager: str) -> dict:
            done = subprocess.run(net.command(LAPTOP, [str(cross), "status", "--json", "--manager", manager,
                                                       "--zenoh-connect", hub, "--zenoh-credentials",
                                                       str(creds / "observer.cred")]),
                                  capture_output=True, text=True, timeout=60, env=env, cwd=work)
            assert done.returncode == 0, done.stderr
            [answer] = json.loads(done.stdout)
            return answer

        pids, manager_pids = {}, {}
        for robot in ROBOTS:
            answer = status(f"blue-{robot}")
            procs = answer["processes"]
            assert {p["state"] for p in procs} == {"running"} and len(procs) == len(roles)
            pids[robot], manager_pids[robot] = [p["pid"] for p in procs], answer["pid"]
            for pid in [answer["pid"], *pids[robot]]:
                executable = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")[0].decode()
                assert executable.startswith(str(venv)), executable
            presented = {Path(_environ(pid)["CROSS_ZENOH_CREDENTIALS"]).name for pid in pids[robot]}
            assert presented == {f"blue-{robot}-{role}.cred" for role in roles}, "each role its own user"

        # robot 2's link down: doctor names it, and robot 1 is still live (in the same report)
        net.link("robot2", up=False)
        done = wait_for(lambda: robot_missing(2), 30, 0.2)
        assert done is not None, "doctor never saw robot 2 go"
        assert done.returncode == 1 and live(done).get("blue/1") == roles
        assert len(problems(done)) == 1, done.stdout
        assert all(_alive(pid) for pid in pids[2]), "a robot's stack keeps running while its link is down"

        # the link back: robot 2 rejoins with the same processes
        net.link("robot2", up=True)
        back = time.monotonic()
        assert wait_for(all_live, 30, 0.2) is not None, "robot 2 never rejoined"
        rejoined_s = time.monotonic() - back
        assert rejoined_s < 15, rejoined_s
        assert [p["pid"] for p in status("blue-2")["processes"]] == pids[2], "the same processes"

        # robot 2 stopped as its unit stops it (SIGINT to the manager alone): robot 1 plays on
        os.kill(manager_pids[2], signal.SIGINT)
        assert managers[2].wait(20) == 0, "the manager stops cleanly on SIGINT, within TimeoutStopSec"
        assert not any(_alive(pid) for pid in pids[2]), "its roles stopped with it"
        done = wait_for(lambda: robot_missing(2), 30, 0.2)
        assert done is not None and done.returncode == 1 and live(done).get("blue/1") == roles, done and done.stdout

        # started again (after an upgrade, say): every robot and role live again
        managers[2] = start_robot(2)
        assert wait_for(all_live, 120, 0.5) is not None, "robot 2 never came back"

        # the match plays a trial to its end with these robots
        outcome = wait_for(lambda: next((m.group(1) for line in list(results)
                                       if (m := re.search(r"\boutcome=(\w+)", line))), None), 240, 0.5)
        assert outcome in OUTCOMES, list(results)
    finally:
        for proc in reversed(started):
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for proc in reversed(started):
            try:
                proc.wait(20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(10)
