"""Least privilege on real zenoh sessions over loopback: a robot's user publishes only under its
robot, a role's user only under its role of its robot, so a blue process can no longer speak for
the other blue robot (issue: one forged command pinned blue/2) or for another role of its own."""

from __future__ import annotations

import contextlib
from pathlib import Path

import pytest

from cross import compose, compose_processes, keys, security
from cross.session import open_session
from security_harness import Heard, arrives, client_config, free_port, hub_config, until_heard, wait_for

ROOT = Path(__file__).resolve().parents[2]
ROLES = ["vision", "control", "communication"]
USERS = ["blue-1", "blue-1-vision", "blue-1-control", "blue-2-control", "blue-1-communication", "sim", "observer"]


@pytest.fixture
def members(tmp_path):
    """A secure hub of a folder with robot and role users; one session per user of USERS."""
    folder = tmp_path / "creds"
    security.make_credentials(folder, ["blue"], {"blue": [1, 2]}, ROLES)
    port = free_port()
    with contextlib.ExitStack() as stack:
        stack.enter_context(open_session(hub_config(port, folder)))
        sessions = {}
        for user in USERS:
            session = stack.enter_context(open_session(client_config(port, security.credential_path(folder, user))))
            sessions[user] = (session, Heard(session))
        sim = sessions["sim"][0]
        for user in USERS:
            if user != "sim":
                assert until_heard(sessions[user][1], lambda: sim.put(keys.SIM_CLOCK, b"ready"), b"ready"), user
        for _, heard in sessions.values():
            heard.clear()
        yield folder, sessions


def command(robot: int) -> str:
    return keys.data_key("blue", robot, "control", "command")


def test_a_robot_or_role_speaks_only_for_itself(members):
    _, sessions = members
    sim_heard, observer_heard = sessions["sim"][1], sessions["observer"][1]
    forgeries = [("blue-1", command(2)), ("blue-1-vision", command(1)), ("blue-1-control", command(2)),
                 ("blue-1-vision", keys.data_key("blue", 2, "vision", "head"))]
    for user, key in forgeries:
        sessions[user][0].put(key, f"forged by {user}".encode())
    # the controls, each after its sender's forgery: a role's own key, a robot's own key
    sessions["blue-1-control"][0].put(command(1), b"blue-1-control's own")
    sessions["blue-2-control"][0].put(command(2), b"blue-2-control's own")
    sessions["blue-1"][0].put(command(1), b"blue-1's own")
    sessions["blue-1-vision"][0].put(keys.data_key("blue", 1, "vision", "head"), b"blue-1-vision's own")
    for control in [b"blue-1-control's own", b"blue-2-control's own", b"blue-1's own", b"blue-1-vision's own"]:
        assert arrives(sim_heard, control), control
    assert arrives(observer_heard, b"blue-1-vision's own")
    assert not [p for p in sim_heard.payloads() + observer_heard.payloads() if p.startswith(b"forged")]


def test_a_role_declares_only_its_own_token_and_reads_its_robot_and_the_team_channel(members):
    _, sessions = members
    vision, communication = sessions["blue-1-vision"][0], sessions["blue-1-communication"]
    observer_heard = sessions["observer"][1]
    forged = vision.liveliness().declare_token("@cross/lv/blue/1/decision")
    own = vision.liveliness().declare_token("@cross/lv/blue/1/vision")
    assert wait_for(lambda: observer_heard.has("@cross/lv/blue/1/vision"), 5)  # declared after the forged one
    assert "@cross/lv/blue/1/decision" not in observer_heard.tokens
    # the teammate's team channel reaches blue-1's communication; blue-2's pose does not
    sessions["blue-2-control"][0].put(keys.data_key("blue", 2, "control", "command"), b"not for blue-1")
    assert arrives(sessions["sim"][1], b"not for blue-1")  # the hub has routed it
    sessions["sim"][0].put(keys.sim_key("blue", 2, "camera"), b"blue-2's camera")
    sessions["sim"][0].put(keys.sim_key("blue", 1, "camera"), b"blue-1's camera")
    assert arrives(communication[1], b"blue-1's camera")  # behind both on the hub's link to it
    assert b"not for blue-1" not in communication[1].payloads() and b"blue-2's camera" not in communication[1].payloads()
    forged.undeclare()
    own.undeclare()


def test_a_secure_launch_gives_each_role_process_its_own_credential_when_the_folder_has_one(members):
    folder, _ = members
    loaded = compose.load(ROOT / "compose" / "match.toml", [f'zenoh.credentials="{folder}"'])
    env = {spec.name: spec.env.get("CROSS_ZENOH_CREDENTIALS", "") for spec in compose_processes.processes(loaded)}
    assert env["blue-1-vision"].endswith("blue-1-vision.cred")
    assert env["blue-2-control"].endswith("blue-2-control.cred")
    assert env["blue-1-decision"].endswith("blue-1.cred"), "no role user made for decision: the robot's"
    assert env["red-1-vision"].endswith("red.cred"), "a team made without robots keeps its team user"
    per_robot = compose.load(ROOT / "compose" / "match.toml", [f'zenoh.credentials="{folder}"', 'run.process_per="robot"'])
    env = {spec.name: spec.env.get("CROSS_ZENOH_CREDENTIALS", "") for spec in compose_processes.processes(per_robot)}
    assert env["blue-1"].endswith("blue-1.cred"), "a robot's process presents the robot's credential"
    assert env["red-2"].endswith("red.cred"), "a team made without robots keeps its team user"
