"""Shared helpers of the simulator's tests: small scenarios written inline, played in a real world."""

from __future__ import annotations

import pytest

from sim_bridge.scenario import Scenario, parse_scenario
from sim_helpers import scenario_toml


@pytest.fixture
def make_scenario():
    def make(robots, ball, **kwargs) -> Scenario:
        return parse_scenario(scenario_toml(robots, ball, **kwargs), "test.toml")
    return make
