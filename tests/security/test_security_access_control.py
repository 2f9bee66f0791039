"""The secure hub on real zenoh sessions over loopback: authentication and the team policy."""

from __future__ import annotations

import contextlib
import time

import pytest

from cross import security
from cross.config import ConfigError
from cross.session import open_session
from security_harness import Heard, client_config, free_port, hub_config, wait_for

SETTLE_S = 0.5  # after a marker arrived, how long a forbidden message is still given to show up


@pytest.fixture
def network(creds):
    """A secure hub and one client session per user: {user: (session, Heard)}."""
    port = free_port()
    with contextlib.ExitStack() as stack:
        stack.enter_context(open_session(hub_config(port, creds)))
        sessions = {}
        for user in ["blue", "red", "sim", "observer"]:
            session = stack.enter_context(open_session(client_config(port, security.credential_path(creds, user))))
            sessions[user] = (session, Heard(session))
        time.sleep(0.3)  # declarations reach the hub
        yield port, sessions


@pytest.mark.parametrize("password", ["wrong", None])
def test_a_client_with_a_wrong_or_no_password_cannot_connect(creds, tmp_path, password):
    port = free_port()
    bad = tmp_path / "bad.cred"
    if password is not None:
        security._write_private(bad, f"blue:{password}\n")
    with open_session(hub_config(port, creds)):
        with pytest.raises(ConfigError, match="cannot connect to .*refused this session's credentials"):
            with open_session(client_config(port, bad if password else "")):
                pass


def test_a_peer_with_wrong_credentials_gets_nothing_in_and_hears_nothing(network, tmp_path):
    port, sessions = network
    bad = tmp_path / "bad.cred"
    security._write_private(bad, "blue:not-the-password\n")
    with open_session(client_config(port, bad, mode="peer")) as intruder:
        heard = Heard(intruder)
        time.sleep(0.3)
        intruder.put("cross/blue/1/control/command", b"forged")
        intruder.put("cross/sim/blue/1/camera", b"forged")
        blue = sessions["blue"][0]
        blue.put("cross/blue/1/localization/pose", b"ours")
        observer = sessions["observer"][1]
        assert wait_for(lambda: observer.has("cross/blue/1/localization/pose"), 5)
        time.sleep(SETTLE_S)
        assert not observer.has("cross/blue/1/control/command")
        assert not sessions["sim"][1].has("cross/blue/1/control/command")
        assert not sessions["blue"][1].has("cross/sim/blue/1/camera")
        assert "cross/blue/1/localization/pose" not in heard.keys


def test_the_right_credentials_carry_the_match_traffic(network):
    _, sessions = network
    (blue, blue_heard), (sim, sim_heard), (red, red_heard) = sessions["blue"], sessions["sim"], sessions["red"]
    sim.put("cross/sim/blue/1/camera", b"frame")
    sim.put("cross/sim/clock", b"tick")
    sim.put("cross/sim/referee", b"play")
    blue.put("cross/blue/1/control/command", b"walk")
    blue.put("cross/blue/2/communication/team", b"mate")
    token = blue.liveliness().declare_token("@cross/lv/blue/1/vision")
    assert wait_for(lambda: all(blue_heard.has(k) for k in [
        "cross/sim/blue/1/camera", "cross/sim/clock", "cross/sim/referee"]), 5)
    assert wait_for(lambda: sim_heard.has("cross/blue/1/control/command"), 5)
    assert wait_for(lambda: sessions["observer"][1].has("@cross/lv/blue/1/vision"), 5)
    assert wait_for(lambda: red_heard.has("cross/sim/clock"), 5)
    token.undeclare()


def test_another_team_can_neither_publish_into_nor_read_our_keys(network, creds):
    port, sessions = network
    blue, red = sessions["blue"][0], sessions["red"][0]
    # red forges into blue's data, blue's sensors, the simulator's clock and blue's liveliness,
    # then marks the end of its burst on its own key: the hub forwards one session in order.
    for key in ["cross/blue/1/control/command", "cross/sim/blue/1/camera", "cross/sim/clock"]:
        red.put(key, b"forged")
    forged_token = red.liveliness().declare_token("@cross/lv/blue/1/decision")
    red.put("cross/red/1/control/command", b"marker")
    assert wait_for(lambda: b"marker" in sessions["observer"][1].payloads(), 5)
    assert wait_for(lambda: b"marker" in sessions["sim"][1].payloads(), 5)
    # a second red session reads: its subscribers ask for everything
    with open_session(client_config(port, security.credential_path(creds, "red"))) as red_reader:
        spy = Heard(red_reader)
        time.sleep(0.3)
        blue.put("cross/blue/1/localization/pose", b"secret")
        blue_token = blue.liveliness().declare_token("@cross/lv/blue/1/vision")
        sessions["sim"][0].put("cross/sim/blue/1/camera", b"blue's frame")
        sessions["sim"][0].put("cross/sim/red/1/camera", b"red's frame")
        assert wait_for(lambda: sessions["observer"][1].has("@cross/lv/blue/1/vision"), 5)
        assert wait_for(lambda: b"red's frame" in spy.payloads(), 5)
        assert wait_for(lambda: b"blue's frame" in sessions["blue"][1].payloads(), 5)
        time.sleep(SETTLE_S)
        for user in ["blue", "sim", "observer"]:
            assert b"forged" not in sessions[user][1].payloads(), f"red's forgery reached {user}"
        assert "@cross/lv/blue/1/decision" not in sessions["observer"][1].tokens
        assert "@cross/lv/blue/1/decision" not in sessions["blue"][1].tokens
        assert spy.payloads() == [b"red's frame"]
        assert not [key for key in spy.tokens if key.startswith("@cross/lv/blue/")]
        blue_token.undeclare()
    forged_token.undeclare()


def test_the_observer_reads_everything_and_publishes_nothing(network):
    _, sessions = network
    observer, blue_heard = sessions["observer"][0], sessions["blue"][1]
    observer.put("cross/blue/1/control/command", b"from the stands")
    sessions["sim"][0].put("cross/sim/truth", b"truth")
    sessions["sim"][0].put("cross/sim/blue/1/imu", b"imu")
    assert wait_for(lambda: sessions["observer"][1].has("cross/sim/truth") and blue_heard.has("cross/sim/blue/1/imu"), 5)
    time.sleep(SETTLE_S)
    assert not sessions["sim"][1].has("cross/blue/1/control/command")
    assert not blue_heard.has("cross/sim/truth"), "no role may read the ground truth"
