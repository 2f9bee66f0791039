"""The vision step alone: ball filter, frame conversion, head control."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cross.messages import Camera, Detection, Odometry
from processes.field import to_robot
from processes.vision import Vision, VisionParams
from role_synthetic import camera_frame


def test_robot_and_goalpost_percepts_are_turned_by_the_head_pan() -> None:
    cam = Camera(tick=0, head_pan_rad=0.5, head_tilt_rad=0.0, detections=[
        Detection(kind="robot", bearing_rad=0.25, distance_m=2.0, team="red"),
        Detection(kind="goalpost", bearing_rad=-0.5, distance_m=3.0, side=-1),
    ])
    percepts, _ = Vision().step(cam)
    (robot,), (post,) = percepts.robots, percepts.goalposts
    assert (robot.x_m, robot.y_m, robot.team) == pytest.approx((2 * math.cos(0.75), 2 * math.sin(0.75), "red"))
    assert (post.x_m, post.y_m, post.side) == pytest.approx((3.0, 0.0, -1))
    assert percepts.ball is None


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_ball_filter_converges_on_a_noisy_rolling_ball_while_the_robot_walks(seed: int) -> None:
    rng = np.random.default_rng(seed)
    vision = Vision()
    dt = vision.p.period_s
    v0 = np.array([-0.6, 0.2])
    decay = vision.p.velocity_decay_per_s  # the ball slows as the filter's model expects

    def truth(t: float) -> tuple[tuple[float, float, float], np.ndarray, np.ndarray, np.ndarray]:
        pose = (0.1 * t, 0.0, 0.2 * t)  # walking forward while turning left
        ball = np.array([2.5, -0.5]) + v0 * (1 - math.exp(-decay * t)) / decay
        v = v0 * math.exp(-decay * t)
        c, s = math.cos(pose[2]), math.sin(pose[2])
        v_robot = np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1]])
        return pose, ball, np.array(to_robot(pose, *ball)), v_robot

    raw_errors, position_errors, velocity_errors = [], [], []
    pan = 0.0
    for tick in range(120):
        pose, ball, ball_robot, v_true = truth(tick * dt)
        cam = camera_frame(rng, tick, pose, pan, ball=tuple(ball), goalposts=False)
        odometry = Odometry(tick=tick, x_m=pose[0], y_m=pose[1], theta_rad=pose[2])
        percepts, head = vision.step(cam, odometry)
        pan = head.pan_rad
        if tick < 60:
            continue
        assert percepts.ball is not None
        b = percepts.ball
        position_errors.append(math.hypot(b.x_m - ball_robot[0], b.y_m - ball_robot[1]))
        # the ball's own velocity over the ground, in the robot's axes (not the apparent one)
        velocity_errors.append(math.hypot(b.vx_mps - v_true[0], b.vy_mps - v_true[1]))
        for d in cam.detections:
            raw = np.array([d.distance_m * math.cos(d.bearing_rad + cam.head_pan_rad),
                            d.distance_m * math.sin(d.bearing_rad + cam.head_pan_rad)])
            raw_errors.append(float(np.hypot(*(raw - ball_robot))))
    assert len(raw_errors) > 40  # the head kept the ball in view
    assert np.mean(position_errors) < 0.6 * np.mean(raw_errors)
    assert np.mean(velocity_errors) < 0.15


def test_head_tracks_a_seen_ball_and_scans_once_it_is_lost() -> None:
    params = VisionParams()
    vision = Vision(params)
    pan = 0.0
    for tick in range(10):  # a still ball 0.3 rad to the left of the body
        ball = Detection(kind="ball", bearing_rad=0.3 - pan, distance_m=1.5)
        _, head = vision.step(Camera(tick=tick, head_pan_rad=pan, head_tilt_rad=0.0, detections=[ball]))
        pan = head.pan_rad
    assert pan == pytest.approx(0.3, abs=0.02)

    # Ball gone: after the hold time the head sweeps to both limits, within the rate limit.
    visited = []
    for tick in range(10, 10 + 200):
        _, head = vision.step(Camera(tick=tick, head_pan_rad=pan, head_tilt_rad=0.0))
        assert abs(head.pan_rad - pan) <= params.pan_rate_rps * params.period_s + 1e-9
        pan = head.pan_rad
        visited.append(pan)
    assert max(visited) == pytest.approx(params.max_pan_rad)
    assert min(visited) == pytest.approx(-params.max_pan_rad)


def test_track_is_dropped_after_the_ball_is_unseen_for_lost_after_s() -> None:
    vision = Vision()
    vision.step(Camera(tick=0, head_pan_rad=0.0, head_tilt_rad=0.0,
                       detections=[Detection(kind="ball", bearing_rad=0.0, distance_m=1.0)]))
    lost_ticks = int(vision.p.lost_after_s / vision.p.period_s)
    for tick in range(1, lost_ticks + 1):
        percepts, _ = vision.step(Camera(tick=tick, head_pan_rad=0.0, head_tilt_rad=0.0))
        assert percepts.ball is not None and percepts.ball.age_s == pytest.approx(tick * vision.p.period_s)
    percepts, _ = vision.step(Camera(tick=lost_ticks + 2, head_pan_rad=0.0, head_tilt_rad=0.0))
    assert percepts.ball is None


def test_a_ball_far_from_the_track_restarts_it_after_repeated_misses() -> None:
    vision = Vision()
    near = Detection(kind="ball", bearing_rad=0.0, distance_m=1.0)
    far = Detection(kind="ball", bearing_rad=1.0, distance_m=3.0)
    for tick in range(5):
        vision.step(Camera(tick=tick, head_pan_rad=0.0, head_tilt_rad=0.0, detections=[near]))
    for i in range(vision.p.reinit_after_misses):
        percepts, _ = vision.step(Camera(tick=5 + i, head_pan_rad=0.0, head_tilt_rad=0.0, detections=[far]))
        if i < vision.p.reinit_after_misses - 1:
            assert percepts.ball.x_m == pytest.approx(1.0, abs=0.1)  # an outlier is gated out
    assert math.hypot(percepts.ball.x_m, percepts.ball.y_m) == pytest.approx(3.0, abs=0.05)
