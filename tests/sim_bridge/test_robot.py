"""Robots in a real world: walk limits, the ball bounces off bodies, collisions fell, standing up takes seconds."""

from __future__ import annotations

import math

from cross.messages import Command
from sim_bridge.constants import BALL_RADIUS_M, ROBOT_RADIUS_M, STAND_UP_S, WALK_VX_MAX_MPS
from sim_bridge.trial import Trial


def test_walking_respects_the_speed_limit_and_drifts_a_little(make_scenario):
    scenario = make_scenario([("blue", 1, -3.0, -2.0, 0.0)], (3.0, 2.0))
    with Trial(scenario, seed=1, trial=0) as trial:
        start = trial.reset().truth.robots[0]
        for _ in range(100):  # 5 s, asking for 5x the top speed
            obs = trial.step({"blue/1": Command(vx_mps=1.0)}, {})
    end = obs.truth.robots[0]
    travelled = end.x_m - start.x_m
    assert 0.8 * WALK_VX_MAX_MPS * 5 < travelled <= 1.1 * WALK_VX_MAX_MPS * 5
    assert end.y_m != start.y_m  # gait noise
    odometry = obs.odometries["blue/1"]
    assert abs(odometry.x_m - travelled) < 0.2 * travelled and odometry.x_m != travelled


def test_the_ball_bounces_off_a_standing_robot(make_scenario):
    scenario = make_scenario([("blue", 1, -3.0, -2.0, 0.0), ("red", 1, 0.0, 0.0, 3.14)], (-1.5, 0.0))
    with Trial(scenario, seed=0, trial=0) as trial:
        trial.reset()
        trial.world.roll_ball(4.0, 0.0)
        xs = [trial.step({}, {}).truth.ball.x_m for _ in range(60)]
    assert max(xs) < -(ROBOT_RADIUS_M + BALL_RADIUS_M) + 0.02
    assert xs[-1] < max(xs) - 0.05  # it came back


def test_robots_running_into_each_other_can_fall_and_take_seconds_to_stand_up(make_scenario):
    fallen_trials = 0
    for trial_number in range(8):
        scenario = make_scenario([("blue", 1, -0.6, 0.0, 0.0), ("red", 1, 0.6, 0.0, math.pi)], (0.0, 2.5))
        with Trial(scenario, seed=0, trial=trial_number) as trial:
            trial.reset()
            walk = {"blue/1": Command(vx_mps=0.2), "red/1": Command(vx_mps=0.2)}
            for _ in range(100):
                obs = trial.step(walk, {})
                if any(robot.fallen for robot in obs.truth.robots):
                    break
            fallen = [robot for robot in obs.truth.robots if robot.fallen]
            if not fallen:
                continue
            fallen_trials += 1
            key = f"{fallen[0].team}/{fallen[0].robot}"
            assert obs.imus[key].fallen
            up = {key: Command(stand_up=True)}
            ticks = 0
            while trial.step(up, {}).imus[key].fallen and ticks < 200:
                ticks += 1
            assert math.isclose(ticks * 0.05, STAND_UP_S, abs_tol=0.1)
    assert 0 < fallen_trials < 8  # falling is a chance, not a certainty


def test_walking_into_the_ball_pushes_it_along(make_scenario):
    scenario = make_scenario([("blue", 1, -3.0, -2.0, 0.0)], (-2.6, -2.0))
    with Trial(scenario, seed=0, trial=0) as trial:
        trial.reset()
        for _ in range(100):
            obs = trial.step({"blue/1": Command(vx_mps=0.2)}, {})
    robot, ball = obs.truth.robots[0], obs.truth.ball
    assert ball.x_m > -2.6 + 0.5  # carried half a metre and more
    assert ROBOT_RADIUS_M < ball.x_m - robot.x_m < ROBOT_RADIUS_M + BALL_RADIUS_M + 0.05  # at the feet
