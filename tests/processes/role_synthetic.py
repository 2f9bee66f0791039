"""A seeded synthetic camera for testing roles alone: what a robot at a true pose would detect."""

from __future__ import annotations

import math

import numpy as np

from cross.messages import Camera, Detection
from processes.field import GOALPOSTS, to_robot, wrap

FOV_HALF_RAD = math.radians(35.0)
RANGE_M = 3.5


def camera_frame(
    rng: np.random.Generator,
    tick: int,
    pose: tuple[float, float, float],
    pan_rad: float,
    ball: tuple[float, float] | None = None,
    robots: list[tuple[float, float, str]] = (),
    goalposts: bool = True,
    noisy: bool = True,
) -> Camera:
    """The detections of a camera on a robot at ``pose`` (field frame) with the head at ``pan_rad``.

    Noise as the simulated camera: range sigma d/10, bearing sigma 3 degrees.
    """
    seen: list[Detection] = []

    def look(kind: str, x: float, y: float, **extra) -> None:
        rx, ry = to_robot(pose, x, y)
        d = math.hypot(rx, ry)
        bearing = wrap(math.atan2(ry, rx) - pan_rad)
        if d > RANGE_M or abs(bearing) > FOV_HALF_RAD:
            return
        if noisy:
            d = max(0.01, d + rng.normal(0.0, d / 10))
            bearing += rng.normal(0.0, math.radians(3.0))
        seen.append(Detection(kind=kind, bearing_rad=bearing, distance_m=d, **extra))

    if ball is not None:
        look("ball", *ball)
    for x, y, team in robots:
        look("robot", x, y, team=team)
    if goalposts:
        for x, y, side in GOALPOSTS:
            look("goalpost", x, y, side=side)
    return Camera(tick=tick, head_pan_rad=pan_rad, head_tilt_rad=0.0, detections=seen)
