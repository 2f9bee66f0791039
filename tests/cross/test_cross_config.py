import argparse
import json
import queue

import pytest

from cross.config import HUB, ConfigError, SessionConfig, add_session_flags, free_port, from_env, session_config, to_env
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


def test_a_hub_opens_linked_to_what_it_connects_to_and_knows_its_subscribers_and_tokens():
    """A router's open returns once it is linked and has the other side's declarations
    (cross.session waits for them instead of zenoh's scouting delay): one put made at once
    reaches a peer's subscriber, and a liveliness query made at once sees another router's token."""
    peer_at, router_at = f"tcp/127.0.0.1:{free_port()}", f"tcp/127.0.0.1:{free_port()}"
    heard: "queue.SimpleQueue[str]" = queue.SimpleQueue()
    with open_session(SessionConfig(mode="peer", listen=[peer_at], connect=[])) as peer, \
            open_session(SessionConfig(mode="router", listen=[router_at], connect=[])) as router:
        subscriber = peer.declare_subscriber("probe/**", lambda sample: heard.put(str(sample.key_expr)))
        token = router.liveliness().declare_token("probe/token")
        for _ in range(3):
            with open_session(SessionConfig(mode="router", listen=[f"tcp/127.0.0.1:{free_port()}"],
                                            connect=[peer_at])) as hub:
                hub.put("probe/once", b"1")  # one put, no retry: it must not be lost
                assert heard.get(timeout=5.0) == "probe/once"
            with open_session(SessionConfig(mode="router", listen=[f"tcp/127.0.0.1:{free_port()}"],
                                            connect=[router_at])) as hub:
                replies = hub.liveliness().get("probe/*", timeout=2.0)
                assert [str(r.ok.key_expr) for r in replies if r.ok is not None] == ["probe/token"]
        token.undeclare()
        subscriber.undeclare()
