"""Localization's opt-in KLD-sampling: the bound's algebra, the count within its floor and
ceiling, fewer particles once converged, and kidnap recovery kept."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, strategies as st

from cross.config import ConfigError
from processes.kld import kld_bound, kld_count, occupied_bins
from processes.localization import Localization, LocalizationParams
from processes.roles import params_of
from localization_walk import Walk, mirrored, pose_error, referee_placing

ADAPTIVE = LocalizationParams(adaptive=True, particles=500, particles_min=80)
Z99 = 2.3263478740408408

poses = st.lists(st.tuples(st.floats(-6, 6), st.floats(-4, 4), st.floats(-math.pi, math.pi)),
                 min_size=1, max_size=60).map(np.array)


@given(st.integers(2, 5000), st.floats(0.01, 0.5))
def test_the_bound_grows_with_the_bins_and_shrinks_with_the_error_allowed(bins: int, epsilon: float) -> None:
    assert kld_bound(bins + 1, epsilon, Z99) > kld_bound(bins, epsilon, Z99) > 0
    assert kld_bound(bins, epsilon / 2, Z99) == pytest.approx(2 * kld_bound(bins, epsilon, Z99))
    # it is (k - 1) / (2 epsilon) times a factor that tends to 1 as k grows
    assert kld_bound(bins, epsilon, Z99) >= (bins - 1) / (2 * epsilon) * 0.999


@given(poses, st.permutations(range(60)))
def test_occupied_bins_count_distinct_cells_whatever_the_order(cloud: np.ndarray, order) -> None:
    k = occupied_bins(cloud, 0.25, 0.25)
    assert k == len(np.unique(np.floor(cloud / 0.25), axis=0))
    shuffled = cloud[[i for i in order if i < len(cloud)]]
    assert occupied_bins(shuffled, 0.25, 0.25) == k
    assert occupied_bins(np.repeat(cloud[:1], 7, axis=0), 0.25, 0.25) == 1
    # finer bins never merge what coarser bins keep apart
    assert occupied_bins(cloud, 0.125, 0.125) >= k


@given(poses, st.integers(1, 300), st.integers(0, 300))
def test_the_count_stays_within_its_floor_and_ceiling(cloud: np.ndarray, floor: int, extra: int) -> None:
    n = kld_count(cloud, floor, floor + extra, 0.05, Z99, 0.25, 0.25)
    assert floor <= n <= floor + extra


def test_parameters_are_checked() -> None:
    with pytest.raises(ConfigError, match="particles_min"):
        params_of("localization", {"adaptive": True, "particles": 200, "particles_min": 300}, LocalizationParams)
    with pytest.raises(ConfigError, match="kld_epsilon"):
        params_of("localization", {"kld_epsilon": 0.0}, LocalizationParams)
    with pytest.raises(ConfigError, match="particles"):
        params_of("localization", {"particles": 0}, LocalizationParams)
    assert params_of("localization", {"adaptive": True, "strategy": "qcbr"}, LocalizationParams).adaptive
    assert params_of("localization", {"particles": 20}, LocalizationParams).particles_min == 20  # an unset floor follows the ceiling
    assert params_of("localization", {"adaptive": False, "particles": 200, "particles_min": 300}, LocalizationParams).particles == 200


def test_a_converged_filter_holds_fewer_particles_and_stays_accurate() -> None:
    walk = Walk(11, start=(2.25, 0.3, 0.25))
    loc = Localization("blue", 1, ADAPTIVE)
    loc.step(referee=referee_placing("blue", 1, 2.0, 0.5, 0.0))
    held = []
    for tick in range(200):
        pose = loc.step(*walk.advance(tick))
        held.append(len(loc.particles))
    assert all(ADAPTIVE.particles_min <= n <= ADAPTIVE.particles for n in held)
    assert np.mean(held[100:]) < 0.6 * ADAPTIVE.particles
    err_m, err_rad = pose_error(pose, walk.truth)
    assert err_m < 0.25 and err_rad < 0.15


def test_an_adaptive_filter_recovers_from_a_kidnap_within_50_updates() -> None:
    walk = Walk(5, start=(2.0, 0.5, 0.0))
    loc = Localization("blue", 1, ADAPTIVE)
    loc.step(referee=referee_placing("blue", 1, 2.0, 0.5, 0.0))
    for tick in range(100):
        loc.step(*walk.advance(tick))
    converged = len(loc.particles)
    walk.truth[:] = (2.8, -1.6, 0.6)
    recovered_at, held = None, []
    for tick in range(100, 150):
        pose = loc.step(*walk.advance(tick))
        held.append(len(loc.particles))
        err = min(pose_error(pose, walk.truth)[0], pose_error(pose, mirrored(walk.truth))[0])
        if tick > 100 and err < 0.3:
            recovered_at = tick
            break
    assert recovered_at is not None
    assert max(held) == ADAPTIVE.particles > converged  # the injection draws the ceiling
    assert all(ADAPTIVE.particles_min <= n <= ADAPTIVE.particles for n in held)


def test_the_same_seed_gives_the_same_adaptive_run() -> None:
    def run() -> tuple[list[int], tuple[float, float, float]]:
        walk = Walk(9, start=(2.0, 0.5, 0.0))
        loc = Localization("blue", 1, ADAPTIVE)
        loc.reset(21, (2.0, 0.5, 0.0))
        held = []
        for tick in range(80):
            pose = loc.step(*walk.advance(tick))
            held.append(len(loc.particles))
        return held, (pose.x_m, pose.y_m, pose.theta_rad)
    assert run() == run()


def test_a_floor_at_the_ceiling_replays_the_fixed_count_to_the_bit() -> None:
    """Counting bins draws nothing from the filter's generator: with no room to adapt, the
    adaptive filter makes the very same draws as the fixed one."""
    def run(params: LocalizationParams) -> list[tuple[float, ...]]:
        walk = Walk(3, start=(2.0, 0.5, 0.0))
        loc = Localization("blue", 1, params)
        loc.step(referee=referee_placing("blue", 1, 2.0, 0.5, 0.0))
        out = []
        for tick in range(120):
            if tick == 60:
                walk.truth[:] = (2.8, -1.6, 0.6)  # a kidnap, so the injection runs too
            pose = loc.step(*walk.advance(tick))
            out.append((pose.x_m, pose.y_m, pose.theta_rad, pose.spread_m, pose.spread_rad))
        return out
    assert run(LocalizationParams(adaptive=True, particles_min=500)) == run(LocalizationParams(adaptive=False))
