"""A secure `cross launch`: children are clients that present their team's credential, the
manager's hub applies the team policy, tools join as the observer."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cross import codec, compose, compose_processes, security
from cross.messages import Pose
from cross.session import open_session
from security_harness import Heard, client_config, free_port, wait_for

CROSS_TESTS = Path(__file__).resolve().parents[1] / "cross"
ECHOES = CROSS_TESTS / "data" / "echoes.toml"


def _secure(creds: Path, *more: str) -> list[str]:
    return ["--set", f'zenoh.credentials="{creds}"', *more]


def test_a_secure_compose_makes_every_child_a_client_with_its_own_credential(creds):
    loaded = compose.load(ECHOES, [f'zenoh.credentials="{creds}"'])
    node = compose.node_session(loaded)
    assert node.mode == "client" and node.listen == [] and node.connect == ["tcp/127.0.0.1:7447"]
    hub = compose.hub_session(loaded)
    assert hub.users == str(security.users_path(creds)) and hub.access_control["default_permission"] == "deny"
    assert hub.credentials == "", "a hub that connects nowhere presents no credential"
    by_name = {spec.name: spec.env["CROSS_ZENOH_CREDENTIALS"] for spec in compose_processes.processes(loaded)}
    assert by_name == {"blue-1-echo": str(creds / "blue.cred"), "blue-2-echo": str(creds / "blue.cred"),
                       "red-1-ticker": str(creds / "red.cred")}


def test_a_secure_compose_refuses_a_process_without_a_user_and_a_two_team_single_process(tmp_path, creds):
    path = tmp_path / "c.toml"
    path.write_text('[[process]]\nname = "sim"\nmodule = "sim_bridge.bridge"\n')
    with pytest.raises(compose.ComposeError, match=r"c\.toml: a secure launch needs the user of process 'sim' - at `\$\.process\[0\]\.user`"):
        compose.load(path, [f'zenoh.credentials="{creds}"'])
    with pytest.raises(compose.ComposeError, match="one team's credential only"):
        compose.load(ECHOES, [f'zenoh.credentials="{creds}"', "run.single_process=true"])


def test_a_secure_single_process_keeps_the_roles_out_of_a_simulator_that_would_host_them(tmp_path, creds):
    path = tmp_path / "c.toml"
    path.write_text('[[process]]\nname = "sim"\nmodule = "sim_bridge.bridge"\nuser = "sim"\nhosts_roles = true\n'
                    '[[robots]]\nteam = "blue"\nrobots = [1]\nroles = ["vision"]\n')
    specs = compose_processes.processes(compose.load(path, [f'zenoh.credentials="{creds}"', "run.single_process=true"]))
    assert [spec.name for spec in specs] == ["sim", "roles"] and "--units-json" not in specs[0].argv
    assert specs[1].env["CROSS_ZENOH_CREDENTIALS"] == str(creds / "blue.cred")  # not the simulator's


def test_a_client_manager_joins_the_team_hub_as_its_team_and_so_do_its_children(tmp_path, creds):
    path = tmp_path / "robot.toml"
    path.write_text('[zenoh]\nmode = "client"\nconnect = ["tcp/10.0.0.1:7447"]\n'
                    '[[robots]]\nteam = "blue"\nrobots = [1]\nroles = ["vision"]\n')
    loaded = compose.load(path, [f'zenoh.credentials="{creds}"'])
    hub = compose.hub_session(loaded)
    assert (hub.mode, hub.listen, hub.connect, hub.credentials) == ("client", [], ["tcp/10.0.0.1:7447"], str(creds / "blue.cred"))
    assert hub.users == "" and hub.access_control == {}
    assert compose.node_session(loaded).connect == ["tcp/10.0.0.1:7447"]


def _ping(session, robot: int, tick: int) -> None:
    session.put(f"cross/blue/{robot}/echo/ping", codec.encode(Pose(tick=tick, x_m=1.0, y_m=2.0, theta_rad=0.0)))


def _pong_ticks(heard: Heard, robot: int) -> set[int]:
    decoder, key = codec.Decoder(), f"cross/blue/{robot}/echo/pong"
    return {pose.tick for k, payload in list(heard.samples)
            if k == key and (pose := decoder.decode(k, payload, Pose)) is not None}


@pytest.mark.slow
def test_a_secure_launch_serves_its_team_and_shuts_out_the_other(tmp_path, creds):
    port = free_port()
    hub = f"tcp/127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(CROSS_TESTS), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen(
        [sys.executable, "-m", "cross.cli", "launch", str(ECHOES), *_secure(creds),
         "--set", f'zenoh.listen=["{hub}"]', "--set", f'run.folder="{tmp_path / "runs"}"'],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )
    try:
        observer_cred = security.credential_path(creds, "observer")

        def running() -> bool:
            done = subprocess.run(
                [sys.executable, "-m", "cross.cli", "status", "--json", "--zenoh-connect", hub,
                 "--zenoh-credentials", str(observer_cred)], capture_output=True, text=True, timeout=30)
            if done.returncode != 0:
                return False
            states = {p["name"]: p["state"] for s in json.loads(done.stdout) for p in s["processes"]}
            return set(states.values()) == {"running"} and len(states) == 3

        assert wait_for(running, 60), "the secure launch never had its three roles running"
        with open_session(client_config(port, security.credential_path(creds, "blue"))) as blue, \
                open_session(client_config(port, security.credential_path(creds, "red"))) as red:
            blue_heard, red_heard = Heard(blue), Heard(red)
            time.sleep(0.3)
            for tick in range(40):  # bounded: until blue-1 answers
                _ping(blue, 1, tick)
                if wait_for(lambda: "cross/blue/1/echo/pong" in blue_heard.keys, 0.1):
                    break
            assert "cross/blue/1/echo/pong" in blue_heard.keys
            for tick in range(20):
                _ping(red, 2, 100 + tick)
                time.sleep(0.02)
            assert wait_for(lambda: "cross/red/1/ticker/odometry" in red_heard.keys, 5)
            # the control: blue's own ping to blue-2, after red's; its pong comes back the way a pong
            # to red's pings would have, behind them
            for tick in range(40):
                _ping(blue, 2, 500 + tick)
                if wait_for(lambda: _pong_ticks(blue_heard, 2) & set(range(500, 540)), 0.1):
                    break
            assert _pong_ticks(blue_heard, 2) & set(range(500, 540)), "blue-2 never answered blue"
            assert not _pong_ticks(blue_heard, 2) & set(range(100, 120)), "red's pings reached blue-2"
            assert not [k for k in red_heard.keys if k.startswith("cross/blue/") and k != "cross/blue/2/echo/ping"]
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
        assert proc.returncode == 0, err
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)
