"""Scenario files: the packaged ones load, bad ones get one clear line naming file and field."""

from __future__ import annotations

import pytest

from sim_bridge.scenario import ScenarioError, load_scenario, packaged_scenarios

from sim_helpers import scenario_toml


def test_packaged_scenarios_are_two_attackers_against_defender_and_goalkeeper():
    assert {"midfield", "wing"} <= set(packaged_scenarios())
    for name in packaged_scenarios():
        scenario = load_scenario(name)
        assert scenario.name == name
        roles = sorted((p.team, p.role) for p in scenario.robots)
        assert roles == [("blue", "attacker"), ("blue", "attacker"), ("red", "defender"), ("red", "goalkeeper")]


def test_tuning_scenes_are_training_and_at_least_three_are_held_out():
    groups = {name: load_scenario(name).group for name in packaged_scenarios()}
    assert groups["midfield"] == "training"
    assert groups["wing"] == "training"
    assert len([name for name, group in groups.items() if group == "test"]) >= 3


def test_group_defaults_to_test(tmp_path):
    path = tmp_path / "plain.toml"
    path.write_text(GOOD)
    assert load_scenario(str(path)).group == "test"


GOOD = scenario_toml([("blue", 1, 0.0, 0.0, 0.0)], (1.0, 0.0))


@pytest.mark.parametrize("broken, expected", [
    (GOOD.replace("time_limit_s = 30.0", 'time_limit_s = "long"'), "Expected `float`, got `str` - at `$.time_limit_s`"),
    (GOOD.replace("time_limit_s = 30.0", "time_limit_s = 0"), "Expected `float` > 0.0 - at `$.time_limit_s`"),
    (GOOD.replace("x_m = 1.0", "x_m = 1.0\nz_m = 0.1"), "unknown field `z_m` - at `$.ball`"),
    (GOOD.replace("x_m = 0.0\n", "x_m = 7.0\n"), "robot blue/1 at (7.0, 0.0) is off the 9 x 6 m field - at `$.robots[0]`"),
    (GOOD.replace('team = "blue"', 'team = "Blue Team"'), "at `$.robots[0].team`"),
    (GOOD + GOOD[GOOD.index("[[robots]]"):], "robot blue/1 is placed twice"),
    (GOOD.replace("[[robots]]", "[[robot]]"), "Object contains unknown field `robot`"),
    (GOOD.replace("time_limit_s = 30.0\n", ""), "Object missing required field `time_limit_s`"),
    (GOOD.replace('team = "blue"', 'team = "red"'), "attacking_team 'blue' has no robot"),
    ("name = [", "not valid TOML"),
    ('group = "holdout"\n' + GOOD, "Invalid enum value 'holdout' - at `$.group`"),
    ("group = 1\n" + GOOD, "Expected `str`, got `int` - at `$.group`"),
])
def test_bad_scenario_file_names_file_and_field(tmp_path, broken, expected):
    path = tmp_path / "bad.toml"
    path.write_text(broken)
    with pytest.raises(ScenarioError) as error:
        load_scenario(str(path))
    message = str(error.value)
    assert message.startswith(f"{path}: ")
    assert expected in message
    assert "\n" not in message


def test_unknown_scenario_lists_the_packaged_ones(tmp_path):
    with pytest.raises(ScenarioError, match="packaged: .*midfield.*wing"):
        load_scenario("corner")
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(str(tmp_path / "missing.toml"))
