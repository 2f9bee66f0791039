"""The localization's parameters (:class:`processes.localization.Localization`): the particle
filter's tuning, KLD-sampling, and the opt-in robustness for a kid-size robot's perception
(:mod:`processes.localization_robust`)."""

from __future__ import annotations

import math
from typing import Annotated

import msgspec
from msgspec import Meta


FLOOR = 50  # the adaptive filter's fewest particles, unless particles_min says otherwise


class LocalizationParams(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """Tuning of the particle filter.

    ``adaptive`` turns on KLD-sampling (:mod:`processes.kld`): each resampling draws as many
    particles as the cloud's occupied bins ask for, between ``particles_min`` and ``particles``;
    a resampling that injects recovery poses draws ``particles``, since a lost filter needs them
    all. Off, every resampling keeps ``particles``.
    """

    particles: Annotated[int, Meta(ge=1)] = 500  # the low end of the usual 500-2000: enough here, and cheap
    # KLD-sampling: a trial's filter holds about 125-150 particles on average, not 500, for
    # up to 7 % more error (docs/performance.md, "The adaptive count by default"); false: 500.
    adaptive: bool = True
    # adaptive: the floor (the ceiling is particles); unset, FLOOR or particles if fewer
    particles_min: Annotated[int, Meta(ge=1)] | None = None
    kld_epsilon: Annotated[float, Meta(gt=0.0, le=1.0)] = 0.15  # adaptive: the KL distance bound
    kld_delta: Annotated[float, Meta(gt=0.0, lt=1.0)] = 0.01  # adaptive: held with probability 1 - this
    kld_bin_m: Annotated[float, Meta(gt=0.0)] = 0.25  # adaptive: the bins' size in x and y
    kld_bin_rad: Annotated[float, Meta(gt=0.0)] = 0.25  # adaptive: and in heading
    placement_spread_m: float = 0.4  # covers the scenario's perturbation of kick-off poses
    placement_spread_rad: float = 0.3
    odometry_trans_ratio: float = 0.1  # translation noise per metre walked
    odometry_rot_ratio: float = 0.1  # rotation noise per radian turned
    odometry_rot_per_m: float = 0.05  # rotation noise per metre walked
    odometry_floor_m: float = 0.003
    odometry_floor_rad: float = 0.005
    odometry_jump_m: float = 1.0  # a bigger delta in one step is an odometry reset, not motion
    range_sigma_ratio: float = 0.15
    range_sigma_floor_m: float = 0.1
    bearing_sigma_rad: float = 0.1
    resample_ess_ratio: float = 0.5
    alpha_slow: float = 0.05
    alpha_fast: float = 0.5
    max_injection: float = 0.5  # at most this share of particles is replaced in one step
    injection_ratio: float = 0.5  # inject only once the short average is below this share of the long
    reset_noise_m: float = 0.1
    reset_noise_rad: float = 0.05
    cluster_radius_m: float = 0.5  # the estimate is the mean of the best cluster of this radius
    # Robustness (docs/roles.md, processes/localization_robust.py): each off by default, all four
    # on with robust = true, whatever their own setting.
    robust: bool = False
    unidentified_pairs: bool = False  # two unidentified posts a goal's width apart are its left and right post
    pair_tolerance_m: Annotated[float, Meta(gt=0.0, le=1.0)] = 0.4  # of that width
    imu_heading: bool = False  # the IMU's yaw since kick-off weighs the particles' headings
    imu_heading_tolerance_rad: Annotated[float, Meta(ge=0.0, lt=math.pi)] = math.pi / 3  # no weight within
    imu_heading_sigma_rad: Annotated[float, Meta(gt=0.0, le=math.pi)] = 0.5  # beyond: Gaussian in the excess
    reject_outliers: bool = False  # a post no particle explains is ignored, and counted
    outlier_gate_sigma: Annotated[float, Meta(gt=0.0)] = 4.0
    outlier_patience: Annotated[int, Meta(ge=1)] = 4  # frames of rejections in a row, then they are believed
    guided_resetting: bool = False  # injected poses: plausible ones, the IMU heading for a lone post
    reset_uniform_share: Annotated[float, Meta(ge=0.0, le=1.0)] = 0.0  # of the injected poses, uniform ones
    # Not part of robust: the camera's own latency, a property of the robot (and profile) at hand.
    camera_latency_ticks: Annotated[int, Meta(ge=0, le=10)] = 0  # percepts show the world this many ticks back

    def __post_init__(self) -> None:
        if self.robust:
            self.unidentified_pairs = self.imu_heading = self.reject_outliers = self.guided_resetting = True
        if self.particles_min is None:
            self.particles_min = min(FLOOR, self.particles)
        elif self.adaptive and self.particles_min > self.particles:
            raise ValueError(f"particles_min ({self.particles_min}) is above particles ({self.particles})")
