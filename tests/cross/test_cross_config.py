import json
import argparse

import pytest

from cross.config import HUB, ConfigError, SessionConfig, add_session_flags, from_env, session_config, to_env
from cross.session import open_session, zenoh_config


def test_local_default_is_a_loopback_peer_of_the_hub_without_multicast():
    cfg = SessionConfig()
    assert cfg.mode == "peer" and cfg.connect == [HUB] and cfg.multicast_scouting is False
    assert all("127.0.0.1" in endpoint for endpoint in cfg.listen)
    conf = zenoh_config(cfg)
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False
    assert json.loads(conf.get_json("transport/link/tx/lease")) == 1500


def test_flags_override_environment_which_overrides_the_base():
    parser = argparse.ArgumentParser()
    add_session_flags(parser)
    args = parser.parse_args(["--zenoh-connect", "tcp/127.0.0.1:9000"])
    env = {"CROSS_ZENOH_CONNECT": "tcp/127.0.0.1:8000", "CROSS_ZENOH_MODE": "client"}
    cfg = session_config(args, SessionConfig(mode="router"), env, {"role": "vision"})
    assert cfg.mode == "client"
    assert cfg.connect == ["tcp/127.0.0.1:9000"]
    assert cfg.metadata == {"role": "vision"}


def test_environment_round_trips():
    cfg = SessionConfig(mode="client", connect=["tcp/127.0.0.1:1", "tcp/127.0.0.1:2"], listen=[], lease_s=2.0)
    assert from_env(SessionConfig(), to_env(cfg)) == cfg


@pytest.mark.parametrize(
    "env, field",
    [
        ({"CROSS_ZENOH_MODE": "broker"}, "CROSS_ZENOH_MODE"),
        ({"CROSS_ZENOH_LEASE_S": "soon"}, "CROSS_ZENOH_LEASE_S"),
        ({"CROSS_ZENOH_LEASE_S": "0"}, "lease_s"),
        ({"CROSS_ZENOH_MULTICAST": "yes"}, "CROSS_ZENOH_MULTICAST"),
    ],
)
def test_bad_environment_is_one_line_naming_the_variable(env, field):
    with pytest.raises(ConfigError, match=field) as info:
        from_env(SessionConfig(), env)
    assert "\n" not in str(info.value)


def test_unusable_endpoint_is_a_config_error():
    with pytest.raises(ConfigError, match="zenoh session"):
        with open_session(SessionConfig(listen=["tcp/127.0.0.1:notaport"], connect=[])):
            pass
