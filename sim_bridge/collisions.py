"""Contacts of the kinematic robots with each other and with the goalposts, and the falls they cause.

Kinematic bodies do not collide in PyBullet (they only push the ball), so robots are discs of
``ROBOT_RADIUS_M`` here: overlapping discs are pushed apart equally, a disc inside a post is pushed
out, and two robots meeting fast may fall. Each robot of a pair that comes into contact falls with a
probability growing linearly with the closing speed up to ``FALL_P_MAX`` at
``FALL_CLOSING_SPEED_MPS``; a pair already in contact does not roll again every tick.
"""

from __future__ import annotations

import math

import numpy as np

from sim_bridge.constants import (
    FALL_CLOSING_SPEED_MPS,
    FALL_P_MAX,
    GOALPOST_RADIUS_M,
    HALF_LENGTH_M,
    HALF_WIDTH_M,
    ROBOT_RADIUS_M,
)

# Robots may walk on the KidSize border (1 m around the lines) but not beyond.
BORDER_M = 1.0


def fall_probability(closing_speed_mps: float) -> float:
    """Chance that one robot of a pair meeting at this closing speed falls."""
    return FALL_P_MAX * min(1.0, max(0.0, closing_speed_mps) / FALL_CLOSING_SPEED_MPS)


def contact_pairs(positions: np.ndarray) -> set[tuple[int, int]]:
    """Index pairs (i < j) of robots whose discs overlap; ``positions`` is (n, 2)."""
    n = len(positions)
    if n < 2:
        return set()
    gaps = np.linalg.norm(positions[:, None, :] - positions[None, :, :], axis=-1)
    i, j = np.nonzero(np.triu(gaps < 2 * ROBOT_RADIUS_M, k=1))
    return {(int(a), int(b)) for a, b in zip(i, j)}


def separate(positions: np.ndarray, pairs: set[tuple[int, int]], posts: np.ndarray) -> np.ndarray:
    """Positions moved so that no pair overlaps (each robot moves half the overlap), no robot
    stands in a post, and every robot stays within the border; ``posts`` is (m, 2)."""
    moved = positions.astype(float).copy()
    for i, j in sorted(pairs):
        offset = moved[j] - moved[i]
        gap = float(np.hypot(*offset))
        normal = offset / gap if gap > 1e-9 else np.array([1.0, 0.0])
        overlap = 2 * ROBOT_RADIUS_M - gap
        if overlap > 0:
            moved[i] -= normal * overlap / 2
            moved[j] += normal * overlap / 2
    reach = ROBOT_RADIUS_M + GOALPOST_RADIUS_M
    for k in range(len(moved)):
        for post in posts:
            offset = moved[k] - post
            gap = float(np.hypot(*offset))
            if gap < reach:
                normal = offset / gap if gap > 1e-9 else np.array([-math.copysign(1.0, post[0]), 0.0])
                moved[k] = post + normal * reach
    moved[:, 0] = np.clip(moved[:, 0], -HALF_LENGTH_M - BORDER_M, HALF_LENGTH_M + BORDER_M)
    moved[:, 1] = np.clip(moved[:, 1], -HALF_WIDTH_M - BORDER_M, HALF_WIDTH_M + BORDER_M)
    return moved


def closing_speed(positions: np.ndarray, velocities: np.ndarray, i: int, j: int) -> float:
    """How fast robots i and j approach each other (field-frame velocities, (n, 2))."""
    offset = positions[j] - positions[i]
    gap = float(np.hypot(*offset))
    if gap < 1e-9:
        return 0.0
    return float(-(velocities[j] - velocities[i]) @ (offset / gap))
