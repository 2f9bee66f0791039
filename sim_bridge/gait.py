"""The kinematic walk: from a commanded (vx, vy, ω) to the velocity the body actually moves at.

A real gait neither jumps to a new speed nor walks exactly as told: the command is clipped to the
velocity limits, approached at the acceleration limits, and the result is perturbed by seeded gait
noise (a relative error and an additive one per control tick).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from sim_bridge.constants import (
    GAIT_OMEGA_NOISE_RPS,
    GAIT_SCALE_NOISE,
    GAIT_VELOCITY_NOISE_MPS,
    WALK_ACCEL_MPS2,
    WALK_ALPHA_RPS2,
    WALK_OMEGA_MAX_RPS,
    WALK_VX_BACK_MPS,
    WALK_VX_MAX_MPS,
    WALK_VY_MAX_MPS,
)


class Velocity(NamedTuple):
    """A body velocity in the robot frame."""

    vx_mps: float = 0.0
    vy_mps: float = 0.0
    omega_rps: float = 0.0


STOP = Velocity()


def clip_command(vx_mps: float, vy_mps: float, omega_rps: float) -> Velocity:
    """The command within the walk's velocity limits (non-finite values mean stop)."""
    values = [v if math.isfinite(v) else 0.0 for v in (vx_mps, vy_mps, omega_rps)]
    return Velocity(
        min(max(values[0], -WALK_VX_BACK_MPS), WALK_VX_MAX_MPS),
        min(max(values[1], -WALK_VY_MAX_MPS), WALK_VY_MAX_MPS),
        min(max(values[2], -WALK_OMEGA_MAX_RPS), WALK_OMEGA_MAX_RPS),
    )


def _approach(current: float, target: float, max_change: float) -> float:
    return current + min(max(target - current, -max_change), max_change)


def ramp(current: Velocity, target: Velocity, dt_s: float) -> Velocity:
    """The noiseless gait velocity after ``dt_s``: ``current`` moved towards ``target`` at the
    acceleration limits."""
    return Velocity(
        _approach(current.vx_mps, target.vx_mps, WALK_ACCEL_MPS2 * dt_s),
        _approach(current.vy_mps, target.vy_mps, WALK_ACCEL_MPS2 * dt_s),
        _approach(current.omega_rps, target.omega_rps, WALK_ALPHA_RPS2 * dt_s),
    )


def with_gait_noise(nominal: Velocity, rng: np.random.Generator) -> Velocity:
    """The velocity the feet really produce this tick; standing still stays still."""
    if nominal == STOP:
        return STOP
    n = rng.standard_normal(6).tolist()
    return Velocity(
        nominal.vx_mps * (1.0 + GAIT_SCALE_NOISE * n[0]) + GAIT_VELOCITY_NOISE_MPS * n[3],
        nominal.vy_mps * (1.0 + GAIT_SCALE_NOISE * n[1]) + GAIT_VELOCITY_NOISE_MPS * n[4],
        nominal.omega_rps * (1.0 + GAIT_SCALE_NOISE * n[2]) + GAIT_OMEGA_NOISE_RPS * n[5],
    )


def advance_pose(x_m: float, y_m: float, theta_rad: float, velocity: Velocity, dt_s: float) -> tuple[float, float, float]:
    """The field pose after moving at a constant robot-frame ``velocity`` for ``dt_s``
    (midpoint heading, exact enough at gait speeds)."""
    mid = theta_rad + velocity.omega_rps * dt_s / 2
    c, s = math.cos(mid), math.sin(mid)
    return (
        x_m + (velocity.vx_mps * c - velocity.vy_mps * s) * dt_s,
        y_m + (velocity.vx_mps * s + velocity.vy_mps * c) * dt_s,
        theta_rad + velocity.omega_rps * dt_s,
    )
