"""The kick: a leg swing that, if the ball is in the kick zone at foot contact, sets it rolling.

The request (nominal speed, direction in the robot frame) comes from a ``Command``. The swing lasts
``KICK_DURATION_S`` during which the robot stands; at ``KICK_CONTACT_S`` the foot meets whatever is
in the zone in front of it. The ball leaves with seeded noise on strength and direction, as a real
kick rarely goes exactly where it was aimed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim_bridge.constants import (
    KICK_DIRECTION_LIMIT_RAD,
    KICK_DIRECTION_NOISE_RAD,
    KICK_SPEED_MAX_MPS,
    KICK_SPEED_NOISE,
    KICK_ZONE_HALF_ANGLE_RAD,
    KICK_ZONE_MAX_M,
    KICK_ZONE_MIN_M,
)


@dataclass
class Swing:
    """A kick in progress: what was asked and how far into the swing the leg is."""

    speed_mps: float
    direction_rad: float  # robot frame, clipped to the kick's reach
    left_leg: bool
    elapsed_s: float = 0.0
    struck: bool = False  # the contact moment has passed


def start_swing(speed_mps: float, direction_rad: float, ball_bearing_rad: float) -> Swing:
    """A new swing; the leg on the ball's side kicks (left for a ball to the left)."""
    direction = direction_rad if math.isfinite(direction_rad) else 0.0
    return Swing(
        speed_mps=min(speed_mps, KICK_SPEED_MAX_MPS),
        direction_rad=min(max(direction, -KICK_DIRECTION_LIMIT_RAD), KICK_DIRECTION_LIMIT_RAD),
        left_leg=ball_bearing_rad >= 0.0,
    )


def in_kick_zone(ball_x_m: float, ball_y_m: float) -> bool:
    """Whether a ball at this robot-frame position can be kicked: in front, within reach."""
    distance = math.hypot(ball_x_m, ball_y_m)
    return (KICK_ZONE_MIN_M <= distance <= KICK_ZONE_MAX_M
            and abs(math.atan2(ball_y_m, ball_x_m)) <= KICK_ZONE_HALF_ANGLE_RAD)


def ball_velocity(swing: Swing, robot_theta_rad: float, rng: np.random.Generator) -> tuple[float, float]:
    """The field-frame ground velocity the ball leaves the foot with."""
    speed = max(0.0, swing.speed_mps * (1.0 + KICK_SPEED_NOISE * rng.standard_normal()))
    heading = robot_theta_rad + swing.direction_rad + KICK_DIRECTION_NOISE_RAD * rng.standard_normal()
    return speed * math.cos(heading), speed * math.sin(heading)
