"""What one filter for the four robots of a single-process launch would save (docs/performance.md,
"Where the rest goes"): the localization step of a tick without goalposts (the motion update and
the estimate, two thirds of the steps), taken robot by robot as the role does, against the same
arithmetic on the four robots' particles stacked, with each robot's own generator.

    .venv/bin/python tests/processes/stacked_filter_probe.py [--steps 2000] [--repeat 5]

Prints one JSON line: microseconds per tick of four robots each way (the best of ``--repeat``),
their ratio, and whether the stacked form gave every robot the same pose, to the bit, after a
walk of 20 steps from the same start. A probe of the arithmetic only: the role contract steps one
role at a time, so nothing in a launch takes the four steps together.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import sys
import timeit
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from cross.messages import Odometry  # noqa: E402
from processes.field import relative_motion, wrap_array  # noqa: E402
from processes.localization import Localization  # noqa: E402

ROBOTS = 4
RADIUS_M, TURN_RAD = 0.6, 0.02  # every robot walks a circle: 12 mm and 0.02 rad a tick


def _robots() -> list[Localization]:
    robots = []
    for k in range(ROBOTS):
        robot = Localization("blue", k + 1)
        robot.reset(k, (0.5 * k - 1.0, 0.3 * k, 0.2 * k))
        robots.append(robot)
    return robots


def _odometry(tick: int) -> Odometry:
    heading = TURN_RAD * tick
    return Odometry(tick=tick, x_m=RADIUS_M * math.sin(heading), y_m=RADIUS_M * (1.0 - math.cos(heading)),
                    theta_rad=math.remainder(heading, math.tau))


class Stacked:
    """The robots' particles and weights stacked, ``(robots, n, 3)`` and ``(robots, n)``: the
    role's motion update and estimate, one set of numpy calls for all of them."""

    def __init__(self, robots: list[Localization]) -> None:
        self.p, self.grid = robots[0].p, robots[0]._grid
        self.rngs = [copy.deepcopy(r.rng) for r in robots]  # the same draws, from generators of its own
        self.particles = np.stack([r.particles for r in robots])  # copies
        self.weights = np.stack([r.weights for r in robots])
        nx, ny = self.grid.shape
        self.offsets = (np.arange(len(robots)) * nx * ny)[:, None]
        self.last: tuple[float, float, float] | None = None
        self.trig = (np.cos(self.particles[:, :, 2]), np.sin(self.particles[:, :, 2]))

    def step(self, odometry: Odometry) -> list[tuple[float, ...]]:
        now = (odometry.x_m, odometry.y_m, odometry.theta_rad)
        if self.last is not None:
            self._motion(*relative_motion(self.last, now))
        self.last = now
        return self._estimate()

    def _motion(self, dx: float, dy: float, dtheta: float) -> None:
        p, n = self.p, self.particles.shape[1]
        walked = math.hypot(dx, dy)
        sigma_m = p.odometry_trans_ratio * walked + p.odometry_floor_m
        sigma_rad = p.odometry_rot_ratio * abs(dtheta) + p.odometry_rot_per_m * walked + p.odometry_floor_rad
        noise = np.stack([rng.standard_normal((3, n)) for rng in self.rngs])
        ndx, ndy, ndt = dx + sigma_m * noise[:, 0], dy + sigma_m * noise[:, 1], dtheta + sigma_rad * noise[:, 2]
        x, y, theta = self.particles[:, :, 0], self.particles[:, :, 1], self.particles[:, :, 2]
        c, s = self.trig
        x += c * ndx - s * ndy
        y += s * ndx + c * ndy
        self.particles[:, :, 2] = wrap_array(theta + ndt)

    def _estimate(self) -> list[tuple[float, ...]]:
        pts, w, grid = self.particles, self.weights, self.grid
        nx, ny = grid.shape
        xs, ys = pts[:, :, 0], pts[:, :, 1]
        ix = ((xs - grid.x0) * grid.inv_cell).astype(np.intp)
        iy = ((ys - grid.y0) * grid.inv_cell).astype(np.intp)
        np.minimum(np.maximum(ix, 1, out=ix), nx - 2, out=ix)
        np.minimum(np.maximum(iy, 1, out=iy), ny - 2, out=iy)
        cells = ix * ny + iy
        counts = np.bincount((cells + self.offsets).ravel(), weights=w.ravel(), minlength=len(w) * nx * ny)
        block = np.add.reduce(counts.reshape(len(w), nx * ny)[:, grid._block_cells], axis=1)
        in_block = np.take_along_axis(grid._block_member[np.argmax(block, axis=1)], cells, axis=1)
        wb = w * in_block
        centre = np.matmul(wb[:, None, :], pts[:, :, :2])[:, 0, :] / np.maximum(wb.sum(axis=1), 1e-300)[:, None]
        wm = w * (((xs - centre[:, :1]) ** 2 + (ys - centre[:, 1:]) ** 2) <= grid.cell_m ** 2)
        total = wm.sum(axis=1)[:, None]
        wm = np.where(total > 0, wm / np.where(total > 0, total, 1.0), w)
        self.trig = cos, sin = np.cos(pts[:, :, 2]), np.sin(pts[:, :, 2])
        x, y, s, c = (_dots(wm, column) for column in (xs, ys, sin, cos))
        mean = np.matmul(w[:, None, :], pts[:, :, :2])[:, 0, :]
        spread_m = np.sqrt(_dots(w, (xs - mean[:, :1]) ** 2 + (ys - mean[:, 1:]) ** 2))
        resultant = np.hypot(_dots(w, sin), _dots(w, cos))
        spread_rad = np.sqrt(np.maximum(0.0, -2.0 * np.log(np.maximum(resultant, 1e-12))))
        return [(float(x[k]), float(y[k]), math.atan2(float(s[k]), float(c[k])), float(spread_m[k]),
                 float(spread_rad[k])) for k in range(len(w))]


def _dots(weights: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Each robot's ``weights @ values``, robot by robot as the role's dot products are."""
    return np.matmul(weights[:, None, :], values[:, :, None])[:, 0, 0]


def _per_robot(robots: list[Localization], odometry: Odometry) -> list[tuple[float, ...]]:
    poses = [robot.step(odometry=odometry) for robot in robots]
    return [(pose.x_m, pose.y_m, pose.theta_rad, pose.spread_m, pose.spread_rad) for pose in poses]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=2000, help="ticks timed per repeat (default 2000)")
    parser.add_argument("--repeat", type=int, default=5, help="repeats, the best one counts (default 5)")
    args = parser.parse_args(argv)
    for name in ("steps", "repeat"):
        if getattr(args, name) < 1:
            parser.error(f"--{name}: expected at least 1, got {getattr(args, name)}")

    robots = _robots()
    stacked = Stacked(robots)
    same = all(_per_robot(robots, _odometry(t)) == stacked.step(_odometry(t)) for t in range(20))

    def timed(step) -> float:
        ticks = iter(range(20, 10**9))
        return min(timeit.repeat(lambda: step(_odometry(next(ticks))), number=args.steps, repeat=args.repeat))

    per_robot_us = timed(lambda odometry: _per_robot(robots, odometry)) / args.steps * 1e6
    stacked_us = timed(stacked.step) / args.steps * 1e6
    print(json.dumps({"per_robot_us_per_tick": round(per_robot_us, 1), "stacked_us_per_tick": round(stacked_us, 1),
                      "stacked_over_per_robot": round(stacked_us / per_robot_us, 3), "same_poses": same}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
