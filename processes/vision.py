"""Vision: camera detections -> percepts in the robot frame, and head control.

The ball is tracked by a constant-velocity Kalman filter in the robot frame. Between frames the
track is carried along with the robot's own motion (odometry delta), so walking and turning do
not look like ball motion. Robots and goalposts are only turned from the camera frame into the
robot frame by the head pan. The head tracks the ball while it is seen and sweeps a scan pattern
once it has been lost for a moment.

The ball percept's velocity is the ball's own motion over the ground, in the robot's axes: the
robot's walking and turning are taken out by the odometry compensation.
"""

from __future__ import annotations

import math

import msgspec
import numpy as np
# LAPACK's gufuncs themselves, which np.linalg.solve and inv call: the same floats without the
# wrappers' checks and error state, which are most of a 2 x 2 call's cost.
from numpy.linalg import _umath_linalg

from cross.messages import (
    BallPercept, Camera, Detection, GoalpostPercept, Head, Odometry, Percepts, RobotPercept,
)
from cross import keys
from cross.role import Input, OnTick, Output, Role, RoleContext, same_tick
from cross.role_process import main
from processes.field import polar_to_xy, relative_motion, wrap
from processes.roles import params_of


class VisionParams(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """Tuning of the vision role; defaults match the simulated camera and a kid-size head."""

    period_s: float = 0.05  # camera period, to turn tick differences into time
    range_sigma_ratio: float = 0.1  # range noise grows with distance (sigma = d/10)
    range_sigma_floor_m: float = 0.02
    bearing_sigma_rad: float = math.radians(3.0)
    accel_sigma_mps2: float = 1.0  # process noise: unmodelled ball acceleration (kicks, bumps)
    velocity_decay_per_s: float = 0.5  # rolling friction, as an exponential decay rate
    odometry_sigma_m: float = 0.01  # noise added per frame for the ego-motion compensation
    gate_chi2: float = 16.0  # Mahalanobis gate for associating a detection with the track
    reinit_after_misses: int = 3  # gated-out detections in a row that restart the track
    lost_after_s: float = 3.0  # the track is dropped once unseen this long
    track_hold_s: float = 0.6  # the head keeps looking where the ball was for this long
    max_pan_rad: float = math.radians(120.0)
    pan_rate_rps: float = math.radians(60.0)  # the head servo's speed: asking for more only lags
    scan_rate_rps: float = math.radians(60.0)
    tilt_rad: float = 0.0


class BallFilter:
    """A constant-velocity Kalman filter of the ball in the robot frame.

    State ``[x, y, vx, vy]`` (m, m/s). :meth:`predict` moves the state by ``dt`` and by the robot's
    own motion; :meth:`update` fuses one polar detection. ``None`` state means no track.
    """

    _H = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])  # the position is measured
    _EYE4 = np.eye(4)

    def __init__(self, params: VisionParams) -> None:
        self.p = params
        self.state: np.ndarray | None = None
        self.cov = np.zeros((4, 4))
        self._odometry_noise = np.eye(2) * self.p.odometry_sigma_m**2
        self._dt_s: float | None = None  # the step the cached transition below is for

    def _transition(self, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        """The state transition over ``dt_s`` and its process noise, built once per ``dt_s``:
        frames come at a fixed period, so nearly every step asks for the same pair."""
        if dt_s != self._dt_s:
            decay = math.exp(-self.p.velocity_decay_per_s * dt_s)
            f = np.array([[1, 0, dt_s, 0], [0, 1, 0, dt_s], [0, 0, decay, 0], [0, 0, 0, decay]])
            q_acc = self.p.accel_sigma_mps2**2
            g = np.array([[dt_s**2 / 2, 0], [0, dt_s**2 / 2], [dt_s, 0], [0, dt_s]])
            self._f, self._q, self._dt_s = f, g @ g.T * q_acc, dt_s
        return self._f, self._q

    def reset(self) -> None:
        self.state = None
        self.cov = np.zeros((4, 4))

    def predict(self, dt_s: float, ego: tuple[float, float, float]) -> None:
        """Advance by ``dt_s`` seconds while the robot moved by ``ego`` (its previous frame)."""
        if self.state is None:
            return
        dx, dy, dtheta = ego
        c, s = math.cos(-dtheta), math.sin(-dtheta)
        turn = np.array([[c, -s, 0.0, 0.0], [s, c, 0.0, 0.0], [0.0, 0.0, c, -s], [0.0, 0.0, s, c]])
        rot = turn[:2, :2]
        x = self.state.copy()
        x[:2] = rot @ (x[:2] - np.array([dx, dy]))
        x[2:] = rot @ x[2:]
        cov = turn @ self.cov @ turn.T
        cov[:2, :2] += self._odometry_noise

        f, q = self._transition(dt_s)
        self.state = f @ x
        self.cov = f @ cov @ f.T + q

    def measurement(self, bearing_rad: float, distance_m: float) -> tuple[np.ndarray, np.ndarray]:
        """A polar detection (robot frame) as a Cartesian point and its covariance."""
        z = np.array(polar_to_xy(bearing_rad, distance_m))
        sd = self.p.range_sigma_ratio * distance_m + self.p.range_sigma_floor_m
        sb = self.p.bearing_sigma_rad
        c, s = math.cos(bearing_rad), math.sin(bearing_rad)
        jac = np.array([[c, -distance_m * s], [s, distance_m * c]])
        return z, jac @ np.array([[sd**2, 0.0], [0.0, sb**2]]) @ jac.T

    def gate(self, z: np.ndarray, r: np.ndarray) -> float:
        """The squared Mahalanobis distance of a measurement from the track (inf without one)."""
        if self.state is None:
            return math.inf
        innov = z - self.state[:2]
        s = self.cov[:2, :2] + r
        distance = float(innov @ _umath_linalg.solve1(s, innov, signature="dd->d"))
        if not math.isfinite(distance):  # singular or not finite: np.linalg's answer or its error, as ever
            distance = float(innov @ np.linalg.solve(s, innov))
        return distance

    def update(self, z: np.ndarray, r: np.ndarray) -> None:
        """Fuse a measurement; starts a track (at rest, wide velocity) if there is none."""
        if self.state is None:
            self.state = np.array([z[0], z[1], 0.0, 0.0])
            self.cov = np.zeros((4, 4))
            self.cov[:2, :2] = r
            self.cov[2:, 2:] = np.eye(2) * 1.0
            return
        h = self._H
        s = h @ self.cov @ h.T + r
        s_inv = _umath_linalg.inv(s, signature="d->d")
        if not math.isfinite(np.add.reduce(s_inv, axis=None)):  # singular: as for the gate
            s_inv = np.linalg.inv(s)
        k = self.cov @ h.T @ s_inv
        self.state = self.state + k @ (z - h @ self.state)
        self.cov = (self._EYE4 - k @ h) @ self.cov


class Vision:
    """The vision role as a pure step.

    ``step(camera, odometry)`` -> ``(Percepts, Head)``: one call per camera frame; ``odometry``
    is the latest dead-reckoned pose (``None`` if none yet), used only through its change since the
    previous frame.
    """

    def __init__(self, params: VisionParams | None = None) -> None:
        self.p = params or VisionParams()
        self.ball = BallFilter(self.p)
        self.reset()

    def reset(self) -> None:
        """Forget the ball track, the head state and the previous frame."""
        self.ball.reset()
        self.ball_age_s = math.inf
        self.misses = 0
        self.last_tick: int | None = None
        self.last_stamp_ns: int | None = None
        self.last_odometry: tuple[float, float, float] | None = None
        self.pan_rad: float | None = None
        self.scan_direction = 1.0

    def step(self, camera: Camera, odometry: Odometry | None = None) -> tuple[Percepts, Head]:
        dt = self._elapsed_s(camera)
        ego = self._ego_motion(odometry)
        self.ball.predict(dt, ego)
        self.ball_age_s += dt

        pan = camera.head_pan_rad
        balls = [d for d in camera.detections if d.kind == "ball"]
        self._track_ball(balls, pan)
        if self.ball_age_s > self.p.lost_after_s:
            self.ball.reset()

        percepts = Percepts(
            tick=camera.tick,
            ball=self._ball_percept(),
            robots=[
                RobotPercept(x_m=x, y_m=y, team=d.team)
                for d in camera.detections if d.kind == "robot"
                for x, y in [polar_to_xy(d.bearing_rad + pan, d.distance_m)]
            ],
            goalposts=[
                GoalpostPercept(x_m=x, y_m=y, side=d.side)
                for d in camera.detections if d.kind == "goalpost"
                for x, y in [polar_to_xy(d.bearing_rad + pan, d.distance_m)]
            ],
            head_pan_rad=pan,
        )
        return percepts, self._head(camera.tick, pan, dt)

    def _elapsed_s(self, camera: Camera) -> float:
        if camera.tick >= 0 and self.last_tick is not None and self.last_tick >= 0:
            dt = (camera.tick - self.last_tick) * self.p.period_s
        elif self.last_stamp_ns is not None and camera.stamp_ns > 0:
            dt = (camera.stamp_ns - self.last_stamp_ns) / 1e9
        else:
            dt = 0.0
        self.last_tick, self.last_stamp_ns = camera.tick, camera.stamp_ns
        return max(dt, 0.0)

    def _ego_motion(self, odometry: Odometry | None) -> tuple[float, float, float]:
        if odometry is None:
            return 0.0, 0.0, 0.0
        now = (odometry.x_m, odometry.y_m, odometry.theta_rad)
        before, self.last_odometry = self.last_odometry, now
        return (0.0, 0.0, 0.0) if before is None else relative_motion(before, now)

    def _track_ball(self, balls: list[Detection], pan_rad: float) -> None:
        if not balls:
            return
        measured = [self.ball.measurement(d.bearing_rad + pan_rad, d.distance_m) for d in balls]
        gates = [self.ball.gate(z, r) for z, r in measured]
        best = 0 if len(gates) == 1 else int(np.argmin(gates))
        if self.ball.state is not None and gates[best] > self.p.gate_chi2:
            self.misses += 1
            if self.misses < self.p.reinit_after_misses:
                return
            self.ball.reset()
            best = min(range(len(balls)), key=lambda i: balls[i].distance_m)
        self.misses = 0
        self.ball.update(*measured[best])
        self.ball_age_s = 0.0

    def _ball_percept(self) -> BallPercept | None:
        if self.ball.state is None:
            return None
        x, y, vx, vy = (float(v) for v in self.ball.state)
        return BallPercept(x_m=x, y_m=y, vx_mps=vx, vy_mps=vy, age_s=self.ball_age_s)

    def _head(self, tick: int, measured_pan_rad: float, dt_s: float) -> Head:
        limit = self.p.max_pan_rad
        current = measured_pan_rad if self.pan_rad is None else self.pan_rad
        if self.ball.state is not None and self.ball_age_s <= self.p.track_hold_s:
            wanted = math.atan2(self.ball.state[1], self.ball.state[0])
            wanted = current + wrap(wanted - current)
            rate = self.p.pan_rate_rps
        else:
            # Scan: sweep between the pan limits, reversing at each end.
            if abs(current) >= limit - 1e-9 and math.copysign(1.0, current) == self.scan_direction:
                self.scan_direction = -self.scan_direction
            wanted = self.scan_direction * limit
            rate = self.p.scan_rate_rps
        step = max(-rate * dt_s, min(rate * dt_s, wanted - current))
        self.pan_rad = max(-limit, min(limit, current + step))
        return Head(tick=tick, pan_rad=self.pan_rad, tilt_rad=self.p.tilt_rad)


class VisionInputs(msgspec.Struct):
    tick: int
    camera: Camera
    odometry: Odometry | None = None


class VisionOutputs(msgspec.Struct):
    percepts: Percepts
    head: Head


def make_role(ctx: RoleContext) -> Role:
    """Vision under the node shell: steps on each camera frame, with that tick's odometry; a new
    trial forgets the ball."""
    vision = Vision(params_of("vision", ctx.params, VisionParams))

    def step(inputs: VisionInputs) -> VisionOutputs:
        return VisionOutputs(*vision.step(inputs.camera, inputs.odometry))

    return Role(
        name="vision", step=step, reads=VisionInputs, reset=lambda referee: vision.reset(),
        inputs={
            "camera": Input(keys.sim_key(ctx.team, ctx.robot, "camera"), Camera),
            "odometry": same_tick(keys.sim_key(ctx.team, ctx.robot, "odometry"), Odometry),
        },
        outputs={
            "percepts": Output(keys.data_key(ctx.team, ctx.robot, "vision", "percepts"), Percepts),
            "head": Output(keys.data_key(ctx.team, ctx.robot, "vision", "head"), Head),
        },
        trigger=OnTick("camera"),
    )


if __name__ == "__main__":
    raise SystemExit(main(make_role))
