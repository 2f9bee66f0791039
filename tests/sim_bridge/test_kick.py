"""The kick in a real world: a 3 m/s kick rolls the documented band; no ball in the zone, no kick."""

from __future__ import annotations

import math

import pytest

from cross.messages import Command
from sim_bridge.constants import KICK_DURATION_S, KICK_ZONE_MAX_M
from sim_bridge.trial import Trial

# constants.py: a ball rolling at 3 m/s stops after about 3.7 m; the kick's strength noise
# (σ 10 %) spreads that over about 2-6 m.
BAND_M = (2.0, 6.0)
ROBOT = ("blue", 1, -3.0, -2.0, 0.0)


def kick_and_wait(scenario, seed: int, kick: Command, ticks: int = 120):
    """Kick on the first tick, then stand; returns (ball start, ball end, end heading of travel)."""
    with Trial(scenario, seed=seed, trial=0) as trial:
        start = trial.reset().truth.ball
        obs = trial.step({"blue/1": kick}, {})
        for _ in range(ticks):
            obs = trial.step({}, {})
        end = obs.truth.ball
        return start, end


@pytest.mark.parametrize("seed", range(6))
def test_a_3_mps_kick_rolls_the_documented_distance_and_stops(make_scenario, seed):
    scenario = make_scenario([ROBOT], (-3.0 + 0.24, -2.0))
    start, end = kick_and_wait(scenario, seed, Command(kick_speed_mps=3.0))
    travelled = math.hypot(end.x_m - start.x_m, end.y_m - start.y_m)
    assert BAND_M[0] <= travelled <= BAND_M[1]
    assert math.hypot(end.vx_mps, end.vy_mps) < 0.02, "the ball stops within 6 s"
    assert abs(math.atan2(end.y_m - start.y_m, end.x_m - start.x_m)) < math.radians(20)


def test_kick_goes_the_asked_direction(make_scenario):
    scenario = make_scenario([ROBOT], (-3.0 + 0.24, -2.0))
    start, end = kick_and_wait(scenario, 0, Command(kick_speed_mps=2.0, kick_direction_rad=0.5))
    assert abs(math.atan2(end.y_m - start.y_m, end.x_m - start.x_m) - 0.5) < math.radians(20)


@pytest.mark.parametrize("ball", [(-3.0 - 0.24, -2.0), (-3.0 + KICK_ZONE_MAX_M + 0.05, -2.0), (-3.0 + 0.1, -2.0 + 0.2)])
def test_no_kick_when_the_ball_is_outside_the_kick_zone(make_scenario, ball):
    scenario = make_scenario([ROBOT], ball)
    start, end = kick_and_wait(scenario, 0, Command(kick_speed_mps=3.0), ticks=int(KICK_DURATION_S * 20) + 10)
    assert math.hypot(end.x_m - start.x_m, end.y_m - start.y_m) < 0.01
