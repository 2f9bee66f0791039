"""The geometric camera: what each robot's head sees of the ball, other robots and the goalposts.

An object is a candidate when it lies within the horizontal field of view (±``CAMERA_HALF_FOV_RAD``
about the head direction) and within its kind's range (``CAMERA_RANGE_M``). One batched ray test
for all cameras of a tick decides occlusion: a candidate is visible when the ray from the camera to
its centre first hits the candidate itself. A visible object is detected with a probability falling
linearly from ``CAMERA_DETECTION_P_NEAR`` at 0 m to ``CAMERA_DETECTION_P_FAR`` at its range, and
reported with Gaussian noise: σ_d = ``CAMERA_DISTANCE_NOISE``·d and σ_bearing =
``CAMERA_BEARING_NOISE_RAD``, both scaled by the vision noise factor. Bearings are in the camera
frame (counter-clockwise from the head direction), distances on the ground from the robot's axis.
The camera ignores the head tilt (it sees the ground from the feet to the range).

A perception profile (:mod:`sim_bridge.perception`) scales the ranges and adds a miss probability
growing with the camera's rotation rate; it changes probabilities only, so every candidate still
draws the same three numbers (the clean profile draws exactly as the ideal camera).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np

from cross.messages import Detection, Kind
from sim_bridge.constants import (
    CAMERA_BEARING_NOISE_RAD,
    CAMERA_DETECTION_P_FAR,
    CAMERA_DETECTION_P_NEAR,
    CAMERA_DISTANCE_NOISE,
    CAMERA_HALF_FOV_RAD,
    CAMERA_HEIGHT_M,
    CAMERA_RANGE_M,
    CAMERA_RAY_START_M,
)
from sim_bridge.perception import CLEAN, Perception

Point = tuple[float, float, float]


class Viewer(NamedTuple):
    """A camera: its robot's body, position on the ground and head direction (field frame)."""

    body: int
    x_m: float
    y_m: float
    heading_rad: float  # robot yaw + head pan
    rotation_rps: float = 0.0  # how fast the head direction turns over the ground (blur)


class Target(NamedTuple):
    """Something a camera may see; ``z_m`` is the height the occlusion ray aims at."""

    kind: Kind
    body: int
    x_m: float
    y_m: float
    z_m: float
    team: str = ""
    side: int = 0


def wrap(angle_rad: float) -> float:
    """The angle in [-π, π)."""
    return (angle_rad + math.pi) % (2 * math.pi) - math.pi


def detection_probability(kind: Kind, distance_m: float, range_scale: float = 1.0) -> float:
    reach = CAMERA_RANGE_M[kind] if range_scale == 1.0 else CAMERA_RANGE_M[kind] * range_scale
    return CAMERA_DETECTION_P_NEAR + (CAMERA_DETECTION_P_FAR - CAMERA_DETECTION_P_NEAR) * distance_m / reach


def motion_keep(perception: Perception, rotation_rps: float) -> float:
    """The share of detections a camera turning at ``rotation_rps`` keeps (1 when still)."""
    return 1.0 - min(perception.motion_miss_max, perception.motion_miss_per_rps * abs(rotation_rps))


class _Candidate(NamedTuple):
    viewer: int
    target: Target
    distance_m: float
    bearing_rad: float


def _candidates(viewers: Sequence[Viewer], targets: Sequence[Target], range_scale: float) -> list[_Candidate]:
    """Every (viewer, target) in view and range, viewer by viewer, vectorised over all pairs."""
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


def _ray(viewer: Viewer, target: Target, distance_m: float) -> tuple[Point, Point]:
    """From just outside the viewer's own body, at camera height, to the target's centre."""
    share = min(CAMERA_RAY_START_M / distance_m, 1.0)
    start = (
        viewer.x_m + (target.x_m - viewer.x_m) * share,
        viewer.y_m + (target.y_m - viewer.y_m) * share,
        CAMERA_HEIGHT_M + (target.z_m - CAMERA_HEIGHT_M) * share,
    )
    return start, (target.x_m, target.y_m, target.z_m)


def observe(
    viewers: Sequence[Viewer],
    targets: Sequence[Target],
    first_hits: Callable[[list[Point], list[Point]], list[int]],
    rngs: Sequence[np.random.Generator],
    noise_scale: float,
    perception: Perception = CLEAN,
) -> list[list[Detection]]:
    """The detections of every viewer (same order), with one call of ``first_hits`` for all rays.

    ``rngs[i]`` draws viewer i's detection and noise; every candidate draws the same numbers
    whatever ``noise_scale`` is, so a noise study changes only the noise.
    """
    range_scale = perception.detection_range_scale
    candidates = _candidates(viewers, targets, range_scale)
    keep = [motion_keep(perception, v.rotation_rps) for v in viewers] if perception.motion_miss_per_rps else None
    rays = [_ray(viewers[c.viewer], c.target, c.distance_m) for c in candidates]
    hits = first_hits([start for start, _ in rays], [end for _, end in rays])
    detections: list[list[Detection]] = [[] for _ in viewers]
    for candidate, hit in zip(candidates, hits):
        if hit not in (candidate.target.body, -1):
            continue
        rng = rngs[candidate.viewer]
        seen, distance_noise, bearing_noise = rng.random(), rng.standard_normal(), rng.standard_normal()
        kind = candidate.target.kind
        chance = detection_probability(kind, candidate.distance_m, range_scale)
        if seen >= (chance if keep is None else chance * keep[candidate.viewer]):
            continue
        detections[candidate.viewer].append(Detection(
            kind=kind,
            bearing_rad=wrap(candidate.bearing_rad + noise_scale * CAMERA_BEARING_NOISE_RAD * bearing_noise),
            distance_m=max(0.0, candidate.distance_m * (1.0 + noise_scale * CAMERA_DISTANCE_NOISE * distance_noise)),
            team=candidate.target.team,
            side=candidate.target.side,
        ))
    return detections
