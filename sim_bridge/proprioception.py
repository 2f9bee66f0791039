"""What a robot feels of its own motion: an IMU (gyro-integrated yaw, fallen) and leg odometry.

Both integrate the velocity the gait really produced (pushes by other robots are not felt), in the
odometry frame, which is where the robot believed it started: ``(0, 0, 0)`` at the trial's start.
Odometry has a per-trial systematic error of the step length (σ ``ODOMETRY_SCALE_SIGMA``, per
axis) and per-tick noise; the gyro has a per-trial bias (σ ``GYRO_BIAS_SIGMA_RPS``) and per-tick
noise, so both drift away from the truth as a real robot's do.
"""

from __future__ import annotations

import numpy as np

from cross.messages import Imu, Odometry
from sim_bridge import gait
from sim_bridge.constants import (
    GYRO_BIAS_SIGMA_RPS,
    GYRO_NOISE_RPS,
    ODOMETRY_NOISE_MPS,
    ODOMETRY_OMEGA_NOISE_RPS,
    ODOMETRY_SCALE_SIGMA,
)


class Proprioception:
    """Dead reckoning of one robot; draws from its own seeded generator."""

    def __init__(self, rng: np.random.Generator) -> None:
        self._rng = rng
        self._scale = 1.0 + ODOMETRY_SCALE_SIGMA * rng.standard_normal(3)
        self._gyro_bias_rps = GYRO_BIAS_SIGMA_RPS * float(rng.standard_normal())
        self.x_m = self.y_m = self.theta_rad = 0.0
        self.yaw_rad = 0.0
        self.gyro_z_rps = 0.0

    def update(self, executed: gait.Velocity, dt_s: float) -> None:
        """Integrate one tick at the executed gait velocity."""
        noise = self._rng.standard_normal(4)
        sensed = gait.Velocity(
            executed.vx_mps * self._scale[0] + ODOMETRY_NOISE_MPS * noise[0] * (executed != gait.STOP),
            executed.vy_mps * self._scale[1] + ODOMETRY_NOISE_MPS * noise[1] * (executed != gait.STOP),
            executed.omega_rps * self._scale[2] + ODOMETRY_OMEGA_NOISE_RPS * noise[2] * (executed != gait.STOP),
        )
        self.x_m, self.y_m, self.theta_rad = gait.advance_pose(self.x_m, self.y_m, self.theta_rad, sensed, dt_s)
        self.gyro_z_rps = executed.omega_rps + self._gyro_bias_rps + GYRO_NOISE_RPS * float(noise[3])
        self.yaw_rad += self.gyro_z_rps * dt_s

    def imu(self, tick: int, stamp_ns: int, fallen: bool) -> Imu:
        return Imu(tick=tick, stamp_ns=stamp_ns, yaw_rad=float(self.yaw_rad), gyro_z_rps=float(self.gyro_z_rps), fallen=fallen)

    def odometry(self, tick: int, stamp_ns: int) -> Odometry:
        return Odometry(tick=tick, stamp_ns=stamp_ns, x_m=float(self.x_m), y_m=float(self.y_m), theta_rad=float(self.theta_rad))
