"""The camera's candidates, built with fewer numpy calls, are to the bit those of the form first
written (copied below from commit b408c06): the same pairs, in the same order, with the same
distances and bearings, so every camera draws the same numbers and seeded trials replay."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, strategies as st

from sim_bridge.camera import Target, Viewer, _Candidate, _candidates
from sim_bridge.constants import CAMERA_HALF_FOV_RAD, CAMERA_RANGE_M


def reference_candidates(viewers, targets, range_scale):
    if not viewers or not targets:
        return []
    vx, vy, heading, vbody = (np.array(column) for column in zip(*((v.x_m, v.y_m, v.heading_rad, v.body) for v in viewers)))
    tx, ty, reach, tbody = (np.array(column) for column in zip(*((t.x_m, t.y_m, CAMERA_RANGE_M[t.kind], t.body) for t in targets)))
    if range_scale != 1.0:
        reach = reach * range_scale
    dx, dy = tx[None, :] - vx[:, None], ty[None, :] - vy[:, None]
    distance = np.hypot(dx, dy)
    bearing = (np.arctan2(dy, dx) - heading[:, None] + math.pi) % (2 * math.pi) - math.pi
    visible = ((distance > 1e-6) & (distance <= reach[None, :]) & (np.abs(bearing) <= CAMERA_HALF_FOV_RAD)
               & (tbody[None, :] != vbody[:, None]))
    return [_Candidate(int(i), targets[j], float(distance[i, j]), float(bearing[i, j]))
            for i, j in zip(*np.nonzero(visible))]


def _scene(seed: int, viewers: int, balls: int):
    rng = np.random.default_rng(seed)
    robots = [Viewer(10 + i, *rng.uniform((-5, -3.5, -7), (5, 3.5, 7)), float(rng.normal())) for i in range(viewers)]
    targets = [Target("ball", 1, *rng.uniform((-5, -3.5), (5, 3.5)), 0.05) for _ in range(balls)]
    targets += [Target("robot", r.body, r.x_m, r.y_m, 0.2, team="blue") for r in robots]
    targets += [Target("goalpost", 2 + k, x, y, 0.3, side=side)
                for k, (x, y, side) in enumerate([(4.5, 1.3, 1), (4.5, -1.3, -1), (-4.5, -1.3, 1), (-4.5, 1.3, -1)])]
    if viewers and rng.random() < 0.3:  # a target exactly where a viewer stands
        targets.append(Target("ball", 1, robots[0].x_m, robots[0].y_m, 0.05))
    return robots, targets


@given(st.integers(0, 2**32 - 1), st.integers(0, 6), st.integers(0, 2), st.sampled_from([1.0, 0.6, 1.7]))
def test_the_candidates_are_bit_identical(seed: int, viewers: int, balls: int, range_scale: float) -> None:
    robots, targets = _scene(seed, viewers, balls)
    got, want = _candidates(robots, targets, range_scale), reference_candidates(robots, targets, range_scale)
    assert [(c.viewer, c.target) for c in got] == [(c.viewer, c.target) for c in want]
    assert all(type(c.viewer) is int and type(c.distance_m) is float and type(c.bearing_rad) is float for c in got)
    assert np.array([(c.distance_m, c.bearing_rad) for c in got]).tobytes() == \
        np.array([(c.distance_m, c.bearing_rad) for c in want]).tobytes()
