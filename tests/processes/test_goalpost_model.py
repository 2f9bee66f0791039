"""The goalpost sensor model: scoring each observed post against its own side's posts only (and
computing only those when every post seen is of one side) gives, to the bit, what scoring all
four and masking the others gives."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, strategies as st

from processes.field import wrap_array
from processes.goalpost_model import POST_SIDE, POST_XY, log_likelihood

SIGMAS = (0.15, 0.1, 0.1)  # LocalizationParams' range ratio, range floor and bearing sigma


def masked(particles, observed, sides, range_sigma_ratio, range_sigma_floor_m, bearing_sigma_rad):
    """The model as first written: every particle against all four posts, the wrong side masked."""
    r_obs = np.hypot(observed[:, 0], observed[:, 1])
    b_obs = np.arctan2(observed[:, 1], observed[:, 0])
    dx = POST_XY[None, :, 0] - particles[:, 0, None]
    dy = POST_XY[None, :, 1] - particles[:, 1, None]
    r_exp = np.hypot(dx, dy)
    b_exp = np.arctan2(dy, dx) - particles[:, 2, None]
    sigma_r = range_sigma_ratio * r_obs + range_sigma_floor_m
    er = (r_exp[:, None, :] - r_obs[None, :, None]) / sigma_r[None, :, None]
    eb = wrap_array(b_exp[:, None, :] - b_obs[None, :, None]) / bearing_sigma_rad
    ll = -0.5 * (er**2 + eb**2)
    allowed = (sides[:, None] == 0) | (sides[:, None] == POST_SIDE[None, :])
    return np.where(allowed[None, :, :], ll, -np.inf).max(axis=2).sum(axis=1)


@given(st.integers(0, 2**32 - 1), st.integers(1, 600), st.integers(1, 7),
       st.sampled_from(["mixed", "left", "right", "unknown"]))
def test_scoring_against_a_sides_own_posts_is_bit_identical_to_masking(seed, n, k, seen) -> None:
    """Every kind of frame: posts of both sides, of one side only (only that side's two posts
    are computed), and one unidentified post among them; more posts than the four a frame
    can hold, as false positives make."""
    rng = np.random.default_rng(seed)
    particles = np.column_stack([rng.uniform(-5, 5, n), rng.uniform(-3.5, 3.5, n),
                                 rng.uniform(-math.pi, math.pi, n)])
    observed = rng.uniform(-6, 6, (k, 2))
    sides = {"left": np.ones(k, dtype=int), "right": -np.ones(k, dtype=int)}.get(seen, rng.choice([-1, 1], k))
    if seen == "unknown":
        sides[rng.integers(0, k)] = 0
    got = log_likelihood(particles, observed, sides, *SIGMAS)
    assert got.tobytes() == masked(particles, observed, sides, *SIGMAS).tobytes()
