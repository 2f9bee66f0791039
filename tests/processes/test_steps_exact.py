"""The cheaper localization and vision steps give, to the bit, what the steps as first written
gave (copied below from commit 68fe839; the estimate's block sums and membership by lookup, and
the headings' cosines and sines kept for the next motion update, came later): the same floats
from the same inputs and the same random draws, so seeded trials replay (the frozen trials
check it end to end)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, strategies as st

from cross.messages import Odometry
from processes.field import polar_to_xy, relative_motion, wrap_array
from processes.localization import Localization
from processes.vision import BallFilter, VisionParams

seeds = st.integers(0, 2**32 - 1)


def reference_estimate(loc: Localization) -> tuple[float, ...]:
    pts, w, cell = loc.particles, loc.weights, loc.p.cluster_radius_m
    xs, ys = pts[:, 0], pts[:, 1]
    nx, ny = loc._grid.shape
    x0, y0 = -4.5 - 0.5 - cell, -3.0 - 0.5 - cell
    ix = ((xs - x0) * (1.0 / cell)).astype(np.intp)
    iy = ((ys - y0) * (1.0 / cell)).astype(np.intp)
    np.minimum(np.maximum(ix, 1, out=ix), nx - 2, out=ix)
    np.minimum(np.maximum(iy, 1, out=iy), ny - 2, out=iy)
    grid = np.bincount(ix * ny + iy, weights=w, minlength=nx * ny).reshape(nx, ny)
    block = grid[:-2, :-2] + grid[:-2, 1:-1]
    for dx, dy in tuple((dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1))[2:]:
        block += grid[1 + dx:nx - 1 + dx, 1 + dy:ny - 1 + dy]
    bx, by = divmod(int(np.argmax(block)), ny - 2)
    in_block = (np.abs(ix - (bx + 1)) <= 1) & (np.abs(iy - (by + 1)) <= 1)
    cx, cy = (w * in_block) @ pts[:, :2] / max(float(w @ in_block), 1e-300)
    wm = w * (((xs - cx) ** 2 + (ys - cy) ** 2) <= cell * cell)
    total = float(wm.sum())
    wm = wm / total if total > 0 else w
    sin, cos = np.sin(pts[:, 2]), np.cos(pts[:, 2])
    x, y = float(wm @ xs), float(wm @ ys)
    theta = math.atan2(float(wm @ sin), float(wm @ cos))
    mean_x, mean_y = w @ pts[:, :2]
    spread_m = math.sqrt(float(w @ ((xs - mean_x) ** 2 + (ys - mean_y) ** 2)))
    resultant = math.hypot(float(w @ sin), float(w @ cos))
    spread_rad = math.sqrt(max(0.0, -2.0 * math.log(max(resultant, 1e-12))))
    return x, y, theta, spread_m, spread_rad


def reference_motion(loc: Localization, before, now) -> None:
    dx, dy, dtheta = relative_motion(before, now)
    walked = math.hypot(dx, dy)
    p, n = loc.p, len(loc.particles)
    sigma_m = p.odometry_trans_ratio * walked + p.odometry_floor_m
    sigma_rad = p.odometry_rot_ratio * abs(dtheta) + p.odometry_rot_per_m * walked + p.odometry_floor_rad
    noise = loc.rng.standard_normal((3, n))
    ndx, ndy, ndt = dx + sigma_m * noise[0], dy + sigma_m * noise[1], dtheta + sigma_rad * noise[2]
    theta = loc.particles[:, 2]
    c, s = np.cos(theta), np.sin(theta)
    loc.particles[:, 0] += c * ndx - s * ndy
    loc.particles[:, 1] += s * ndx + c * ndy
    loc.particles[:, 2] = wrap_array(theta + ndt)


def cloud(seed: int, n: int, spread: float) -> Localization:
    rng = np.random.default_rng(seed)
    loc = Localization("blue", 1)
    centre = rng.uniform((-5, -3.5, -math.pi), (5, 3.5, math.pi))
    loc.particles = centre + rng.normal(0.0, 1.0, (n, 3)) * (spread, spread, spread / 3)
    loc.particles[:, 2] = wrap_array(loc.particles[:, 2])
    loc.weights = rng.random(n) ** 3
    loc.weights /= loc.weights.sum()
    return loc


@given(seeds, st.integers(1, 700), st.sampled_from([0.05, 0.3, 2.0, 20.0]))
def test_the_estimate_is_bit_identical(seed: int, n: int, spread: float) -> None:
    loc = cloud(seed, n, spread)
    pose = loc.estimate()
    assert (pose.x_m, pose.y_m, pose.theta_rad, pose.spread_m, pose.spread_rad) == reference_estimate(loc)


@given(seeds, st.integers(1, 700), st.tuples(st.floats(-0.05, 0.05), st.floats(-0.05, 0.05), st.floats(-0.2, 0.2)))
def test_the_motion_update_is_bit_identical(seed: int, n: int, move) -> None:
    loc, ref = cloud(seed, n, 0.3), cloud(seed, n, 0.3)
    loc.rng, ref.rng = np.random.default_rng(seed), np.random.default_rng(seed)
    before, now = (0.1, -0.2, 0.3), (0.1 + move[0], -0.2 + move[1], 0.3 + move[2])
    loc.last_odometry = before
    loc._motion_update(Odometry(tick=1, x_m=now[0], y_m=now[1], theta_rad=now[2]))
    reference_motion(ref, before, now)
    assert loc.particles.tobytes() == ref.particles.tobytes()


@given(seeds, st.integers(1, 30))
def test_a_run_of_estimates_and_motion_updates_is_bit_identical(seed: int, steps: int) -> None:
    """The motion update starts from the headings' cosines and sines the estimate kept: after
    any change of the headings (here one made from outside, in place), they are computed again."""
    rng = np.random.default_rng(seed)
    fast, slow = cloud(seed, 300, 0.3), cloud(seed, 300, 0.3)
    fast.rng, slow.rng = np.random.default_rng(seed), np.random.default_rng(seed)
    before = (0.1, -0.2, 0.3)
    for _ in range(steps):
        now = tuple(float(v) for v in np.add(before, rng.normal(0.0, (0.02, 0.02, 0.1))))
        fast.last_odometry = before
        fast._motion_update(Odometry(tick=1, x_m=now[0], y_m=now[1], theta_rad=now[2]))
        reference_motion(slow, before, now)
        before = now
        if rng.random() < 0.3:
            for loc in (fast, slow):
                loc.particles[::7, 2] += 0.01
        pose = fast.estimate()
        assert (pose.x_m, pose.y_m, pose.theta_rad, pose.spread_m, pose.spread_rad) == reference_estimate(slow)
        assert fast.particles.tobytes() == slow.particles.tobytes()


class ReferenceBallFilter(BallFilter):
    """The ball filter's predict and update as first written."""

    def predict(self, dt_s, ego):
        if self.state is None:
            return
        dx, dy, dtheta = ego
        c, s = math.cos(-dtheta), math.sin(-dtheta)
        rot = np.array([[c, -s], [s, c]])
        turn = np.zeros((4, 4))
        turn[:2, :2] = rot
        turn[2:, 2:] = rot
        x = self.state.copy()
        x[:2] = rot @ (x[:2] - np.array([dx, dy]))
        x[2:] = rot @ x[2:]
        cov = turn @ self.cov @ turn.T
        cov[:2, :2] += np.eye(2) * self.p.odometry_sigma_m**2
        decay = math.exp(-self.p.velocity_decay_per_s * dt_s)
        f = np.array([[1, 0, dt_s, 0], [0, 1, 0, dt_s], [0, 0, decay, 0], [0, 0, 0, decay]])
        g = np.array([[dt_s**2 / 2, 0], [0, dt_s**2 / 2], [dt_s, 0], [0, dt_s]])
        self.state = f @ x
        self.cov = f @ cov @ f.T + g @ g.T * self.p.accel_sigma_mps2**2

    def measurement(self, bearing_rad, distance_m):
        z = np.array(polar_to_xy(bearing_rad, distance_m))
        sd = self.p.range_sigma_ratio * distance_m + self.p.range_sigma_floor_m
        c, s = math.cos(bearing_rad), math.sin(bearing_rad)
        jac = np.array([[c, -distance_m * s], [s, distance_m * c]])
        return z, jac @ np.diag([sd**2, self.p.bearing_sigma_rad**2]) @ jac.T

    def gate(self, z, r):
        if self.state is None:
            return math.inf
        innov = z - self.state[:2]
        return float(innov @ np.linalg.solve(self.cov[:2, :2] + r, innov))

    def update(self, z, r):
        if self.state is None:
            return super().update(z, r)
        h = np.zeros((2, 4))
        h[0, 0] = h[1, 1] = 1.0
        s = h @ self.cov @ h.T + r
        k = self.cov @ h.T @ np.linalg.inv(s)
        self.state = self.state + k @ (z - h @ self.state)
        self.cov = (np.eye(4) - k @ h) @ self.cov


@given(seeds, st.integers(1, 60))
def test_the_ball_filter_is_bit_identical(seed: int, frames: int) -> None:
    rng = np.random.default_rng(seed)
    fast, slow = BallFilter(VisionParams()), ReferenceBallFilter(VisionParams())
    for _ in range(frames):
        dt = float(rng.choice([0.05, 0.05, 0.05, 0.1, 0.0, 0.15]))
        ego = tuple(rng.normal(0.0, (0.01, 0.01, 0.05)))
        for f in (fast, slow):
            f.predict(dt, ego)
        if rng.random() < 0.7:
            z, r = fast.measurement(float(rng.uniform(-1.2, 1.2)), float(rng.uniform(0.2, 3.5)))
            assert repr(fast.gate(z, r)) == repr(slow.gate(z, r))
            for f in (fast, slow):
                f.update(z, r)
        assert (fast.state is None) == (slow.state is None)
        if fast.state is not None:
            assert fast.state.tobytes() == slow.state.tobytes() and fast.cov.tobytes() == slow.cov.tobytes()


def test_a_singular_innovation_is_refused_as_numpy_refuses_it() -> None:
    """The gate and the update call LAPACK's gufuncs directly; a system with no solution still
    ends in np.linalg's error (numpy warns of the invalid value first)."""
    ball = BallFilter(VisionParams())
    ball.update(np.array([1.0, 0.5]), np.eye(2) * 0.01)
    assert math.isfinite(ball.gate(np.array([1.1, 0.5]), np.eye(2) * 0.01))  # the control: a track to test
    ball.cov = np.zeros((4, 4))
    with pytest.warns(RuntimeWarning), pytest.raises(np.linalg.LinAlgError):
        ball.gate(np.array([1.1, 0.5]), np.zeros((2, 2)))
    with pytest.warns(RuntimeWarning), pytest.raises(np.linalg.LinAlgError):
        ball.update(np.array([1.1, 0.5]), np.zeros((2, 2)))


@given(st.floats(-4.0, 4.0), st.floats(0.0, 9.0))
def test_the_ball_measurement_is_bit_identical(bearing: float, distance: float) -> None:
    (z, r), (z_ref, r_ref) = (f.measurement(bearing, distance)
                              for f in (BallFilter(VisionParams()), ReferenceBallFilter(VisionParams())))
    assert z.tobytes() == z_ref.tobytes() and r.tobytes() == r_ref.tobytes()
