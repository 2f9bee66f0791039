import pytest

from cross import keys


def test_data_key_names_the_publishers_role():
    assert keys.data_key("blue", 1, "vision", "percepts") == "cross/blue/1/vision/percepts"
    assert keys.heartbeat_key("red", "2", "control") == "cross/red/2/control/heartbeat"


def test_sim_and_liveliness_and_manager_keys():
    assert keys.sim_key("blue", 2, "camera") == "cross/sim/blue/2/camera"
    assert keys.liveliness_key("blue", 1, "vision") == "@cross/lv/blue/1/vision"
    assert keys.manager_liveliness_key("match") == "@cross/lv/manager/match"
    assert keys.manager_status_key("match") == "cross/manager/match/status"
    assert keys.manager_status_key("*") == "cross/manager/*/status"


@pytest.mark.parametrize(
    "call",
    [
        lambda: keys.data_key("Blue", 1, "vision", "percepts"),
        lambda: keys.data_key("blue", 1, "vision", "per/cepts"),
        lambda: keys.data_key("blue", "one", "vision", "percepts"),
        lambda: keys.data_key("sim", 1, "vision", "percepts"),
        lambda: keys.sim_key("blue", 1, ""),
        lambda: keys.manager_status_key("a*b"),
    ],
)
def test_bad_chunks_are_refused_with_the_field_named(call):
    with pytest.raises(keys.KeyChunkError, match=r"team|topic|robot|sensor|manager name|reserved"):
        call()
