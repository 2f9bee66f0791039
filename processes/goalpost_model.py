"""The goalpost sensor model of localization: how likely the posts seen are from each particle,
and the poses that would explain them (sensor resetting, Lenser & Veloso 2000)."""

from __future__ import annotations

import math

import numpy as np

from processes.field import GOALPOSTS, HALF_LENGTH_M, HALF_WIDTH_M, wrap_array

POST_XY = np.array([(x, y) for x, y, _ in GOALPOSTS])
POST_SIDE = np.array([side for _, _, side in GOALPOSTS])
MARGIN_M = 0.5  # robots may stand a little outside the lines
_LEFT_POSTS, _RIGHT_POSTS = np.flatnonzero(POST_SIDE == 1), np.flatnonzero(POST_SIDE == -1)
_ALL_POSTS = np.arange(len(POST_XY))
_POST_X, _POST_Y = POST_XY[:, 0].copy(), POST_XY[:, 1].copy()


def log_likelihood(particles: np.ndarray, observed: np.ndarray, sides: np.ndarray,
                   range_sigma_ratio: float, range_sigma_floor_m: float,
                   bearing_sigma_rad: float) -> np.ndarray:
    """Per particle, the sum over observed posts of :func:`post_log_likelihoods`."""
    return post_log_likelihoods(particles, observed, sides, range_sigma_ratio, range_sigma_floor_m,
                                bearing_sigma_rad).sum(axis=1)


def post_log_likelihoods(particles: np.ndarray, observed: np.ndarray, sides: np.ndarray,
                         range_sigma_ratio: float, range_sigma_floor_m: float,
                         bearing_sigma_rad: float) -> np.ndarray:
    """Per particle and observed post (robot frame, ``(k, 2)``, with their sides), ``(n, k)``:
    the best-matching post's log-likelihood, Gaussian in range (sigma grows with the range) and
    bearing; a post of a known side matches only the posts of that side, an unidentified one
    (side 0) any of the four (maximum-likelihood data association, per particle).

    Each observed post is scored against the map's posts it may be, and only those: when every
    side is known, the two of that side. The arithmetic per (particle, post) pair is the same
    as scoring all four and masking the others, so the result is the same to the bit.
    """
    r_obs = np.hypot(observed[:, 0], observed[:, 1])  # (k,)
    b_obs = np.arctan2(observed[:, 1], observed[:, 0])
    sigma_r = range_sigma_ratio * r_obs + range_sigma_floor_m  # (k,)
    if sides.all():
        # each post seen against the two of its side; when all are of one side (the usual
        # frame), only those two are computed, and broadcast over the posts seen
        one_side = _LEFT_POSTS if (sides > 0).all() else _RIGHT_POSTS if (sides < 0).all() else None
        r_exp, b_exp = _expected(particles, _ALL_POSTS if one_side is None else one_side)
        if one_side is None:
            candidates = np.where(sides[:, None] > 0, _LEFT_POSTS, _RIGHT_POSTS)  # (k, 2)
            r_exp, b_exp = r_exp[:, candidates], b_exp[:, candidates]  # (n, k, 2)
        else:
            r_exp, b_exp = r_exp[:, None, :], b_exp[:, None, :]  # (n, 1, 2)
        er = (r_exp - r_obs[None, :, None]) / sigma_r[None, :, None]  # (n, k, 2)
        eb = wrap_array(b_exp - b_obs[None, :, None]) / bearing_sigma_rad
        return (-0.5 * (er**2 + eb**2)).max(axis=2)
    r_exp, b_exp = _expected(particles, _ALL_POSTS)
    er = (r_exp[:, None, :] - r_obs[None, :, None]) / sigma_r[None, :, None]  # (n, k, 4)
    eb = wrap_array(b_exp[:, None, :] - b_obs[None, :, None]) / bearing_sigma_rad
    ll = -0.5 * (er**2 + eb**2)
    allowed = (sides[:, None] == 0) | (sides[:, None] == POST_SIDE[None, :])  # (k, 4)
    ll = np.where(allowed[None, :, :], ll, -np.inf)
    return ll.max(axis=2)


def _expected(particles: np.ndarray, posts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per particle and map post of ``posts`` (indices into :data:`POST_XY`), ``(n, len(posts))``:
    the range and the bearing (unwrapped) at which the particle would see it."""
    dx = _POST_X[posts][None, :] - particles[:, 0, None]
    dy = _POST_Y[posts][None, :] - particles[:, 1, None]
    return np.hypot(dx, dy), np.arctan2(dy, dx) - particles[:, 2, None]


def poses_explaining(rng: np.random.Generator, count: int, observed: np.ndarray, sides: np.ndarray,
                     noise_m: float, noise_rad: float,
                     heading: tuple[float, float] | None = None) -> np.ndarray:
    """``count`` poses under which the first observed post is where it was seen, with Gaussian
    noise of ``noise_m`` and ``noise_rad``, kept on the pitch and its margin.

    With a left and a right post in view the pose follows from the pair (one per goal);
    otherwise the heading is drawn, uniformly or, given ``heading`` ``(mean, sigma)``, from that
    Gaussian, and the pose put where that post is seen.
    """
    left, right = np.flatnonzero(sides == 1), np.flatnonzero(sides == -1)
    if len(left) and len(right):
        a, b = observed[left[0]], observed[right[0]]
        seen_angle = math.atan2(b[1] - a[1], b[0] - a[0])
        hypotheses = []
        for goal in (0, 2):  # GOALPOSTS holds each goal's left post, then its right post
            pa, pb = POST_XY[goal], POST_XY[goal + 1]
            theta = math.atan2(pb[1] - pa[1], pb[0] - pa[0]) - seen_angle
            c, s = math.cos(theta), math.sin(theta)
            hypotheses.append((pa[0] - (c * a[0] - s * a[1]), pa[1] - (s * a[0] + c * a[1]), theta))
        base = np.array(hypotheses)[rng.integers(0, 2, count)]
    else:
        post = observed[0]
        candidates = np.flatnonzero((sides[0] == 0) | (POST_SIDE == sides[0]))
        chosen = POST_XY[rng.choice(candidates, size=count)]
        theta = rng.uniform(-math.pi, math.pi, count) if heading is None else rng.normal(*heading, count)
        c, s = np.cos(theta), np.sin(theta)
        base = np.column_stack([chosen[:, 0] - (c * post[0] - s * post[1]),
                                chosen[:, 1] - (s * post[0] + c * post[1]), theta])
    poses = base + rng.normal(0.0, 1.0, (count, 3)) * [noise_m, noise_m, noise_rad]
    poses[:, 0] = np.clip(poses[:, 0], -HALF_LENGTH_M - MARGIN_M, HALF_LENGTH_M + MARGIN_M)
    poses[:, 1] = np.clip(poses[:, 1], -HALF_WIDTH_M - MARGIN_M, HALF_WIDTH_M + MARGIN_M)
    poses[:, 2] = wrap_array(poses[:, 2])
    return poses
