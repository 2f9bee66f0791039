"""The camera in a real world: nothing behind the head, nothing through another robot, noise as set."""

from __future__ import annotations

import math

from cross.messages import Head
from sim_bridge.constants import CAMERA_HALF_FOV_RAD
from sim_bridge.trial import Trial

TICKS = 60


def detections(scenario, kind: str, *, absent=frozenset(), head: Head | None = None, vision_noise: float = 1.0):
    """blue/1's detections of ``kind`` over ``TICKS`` ticks of standing still."""
    found = []
    with Trial(scenario, seed=2, trial=0, absent=absent, vision_noise=vision_noise) as trial:
        obs = trial.reset()
        for _ in range(TICKS):
            obs = trial.step({}, {"blue/1": head} if head else {})
            found += [d for d in obs.cameras["blue/1"].detections if d.kind == kind]
    return found


def test_the_camera_does_not_see_behind_or_beside_the_head(make_scenario):
    viewer = ("blue", 1, -2.0, 0.0, 0.0)
    in_front = make_scenario([viewer], (-1.0, 0.0))
    assert len(detections(in_front, "ball")) >= 0.6 * TICKS  # p(detect) is about 0.87 at 1 m
    for x, y in [(-3.0, 0.0), (-2.0, 1.0), (-2.0 + math.cos(CAMERA_HALF_FOV_RAD + 0.1), math.sin(CAMERA_HALF_FOV_RAD + 0.1))]:
        assert detections(make_scenario([viewer], (x, y)), "ball") == []


def test_turning_the_head_turns_the_view(make_scenario):
    beside = make_scenario([("blue", 1, -2.0, 0.0, 0.0)], (-2.0, 1.0))
    seen = detections(beside, "ball", head=Head(pan_rad=math.pi / 2))
    assert len(seen) >= TICKS / 3  # the head needs 1.5 s of the 3 s to turn
    assert all(abs(d.bearing_rad) < CAMERA_HALF_FOV_RAD + 0.2 for d in seen)


def test_the_camera_does_not_see_through_another_robot(make_scenario):
    viewer, blocker = ("blue", 1, -2.0, 0.0, 0.0), ("red", 1, -1.2, 0.0, 3.14)
    scenario = make_scenario([viewer, blocker], (-0.5, 0.0))
    assert detections(scenario, "ball") == []
    robots = detections(scenario, "robot")
    assert robots and {d.team for d in robots} == {"red"}
    assert len(detections(scenario, "ball", absent=frozenset({"red/1"}))) >= 0.6 * TICKS


def test_goalposts_are_reported_with_their_side_and_noise_scales_with_the_factor(make_scenario):
    scenario = make_scenario([("blue", 1, 2.0, 0.0, 0.0)], (0.0, -2.5))
    exact = detections(scenario, "goalpost", vision_noise=0.0)
    true_distance = math.hypot(2.5, 1.35)
    assert {d.side for d in exact} == {1, -1}
    for d in exact:
        assert math.isclose(d.distance_m, true_distance, rel_tol=1e-9)
        assert math.isclose(d.bearing_rad, d.side * math.atan2(1.35, 2.5), rel_tol=1e-9)
    noisy = detections(scenario, "goalpost", vision_noise=2.0)
    spread = [d.distance_m / true_distance - 1 for d in noisy]
    rms = math.sqrt(sum(s * s for s in spread) / len(spread))
    assert 0.1 < rms < 0.3  # σ = 2 × 10 % of the distance
