"""Localization: Monte-Carlo localization from goalposts and odometry -> field-frame pose.

A particle filter over ``(x, y, theta)``, vectorised with numpy:

- *motion update*: each particle moves by the odometry delta since the previous step, in its own
  frame, with noise that grows with the distance walked and the angle turned;
- *measurement update*: each goalpost percept (range and bearing in the robot frame) is scored
  against the known posts of its side in both goals; the two goals look alike, so a post's best
  match is taken (:mod:`processes.goalpost_model`);
- *resampling*: low-variance, when the effective sample size drops; with ``adaptive``, to as
  many particles as KLD-sampling asks for (Fox 2003, :mod:`processes.kld`);
- *recovery*: augmented MCL (Thrun et al., Probabilistic Robotics §8.3.5) tracks short- and
  long-term average observation likelihoods; when the short one falls well behind (the robot was
  kidnapped, or the filter locked onto the wrong place) a share of particles is replaced by poses
  that explain the current goalposts (sensor resetting, Lenser & Veloso 2000).

Goalposts alone cannot tell a pose from its mirror image through the centre spot; the filter is
initialised from the referee's kick-off placement, and odometry keeps it on the right side.
Opt-in (``robust``, :mod:`processes.localization_robust`): unidentified posts named in pairs,
the IMU's heading against the mirror image, a validation gate on false posts, and plausible
injected poses.
"""

from __future__ import annotations

import math
from statistics import NormalDist

import msgspec
import numpy as np

from cross.messages import Imu, Odometry, Percepts, Pose, Referee
from cross import keys
from cross.role import Input, OnTick, Output, Role, RoleContext, same_tick
from cross.role_process import main
from processes.estimate_grid import EstimateGrid
from processes.field import HALF_LENGTH_M, HALF_WIDTH_M, relative_motion, wrap_array
from processes.goalpost_model import log_likelihood, post_log_likelihoods, poses_explaining
from processes.kld import kld_count
from processes.localization_params import LocalizationParams
from processes.localization_robust import OutlierGate, guided_poses, heading_log_weight, paired_sides, seen_from_now
from processes.roles import params_of


class Localization:
    """The localization role as a pure step.

    ``reset(seed, pose)`` starts the filter around ``pose`` (field frame, placement spread), or
    spread over the whole field when ``pose`` is ``None``. ``step(percepts, odometry, referee,
    imu)`` -> ``Pose``: any input may be ``None`` (not new this step); a referee message
    announcing a new trial re-initialises the filter from this robot's placement. ``imu`` is
    read only with ``imu_heading`` or ``guided_resetting``; ``gate.rejected`` counts the posts
    not believed (``reject_outliers``).
    """

    def __init__(self, team: str, robot: int, params: LocalizationParams | None = None) -> None:
        self.team, self.robot = team, robot
        self.p = params or LocalizationParams()
        self._grid = EstimateGrid(self.p.cluster_radius_m)
        self._kld_z = NormalDist().inv_cdf(1.0 - self.p.kld_delta)
        self.reset(0)

    def reset(self, seed: int, pose: tuple[float, float, float] | None = None) -> None:
        self.rng = np.random.default_rng(seed)
        n = self.p.particles
        if pose is None:
            self.particles = np.column_stack([
                self.rng.uniform(-HALF_LENGTH_M, HALF_LENGTH_M, n),
                self.rng.uniform(-HALF_WIDTH_M, HALF_WIDTH_M, n),
                self.rng.uniform(-math.pi, math.pi, n),
            ])
        else:
            self.particles = np.column_stack([
                self.rng.normal(pose[0], self.p.placement_spread_m, n),
                self.rng.normal(pose[1], self.p.placement_spread_m, n),
                wrap_array(self.rng.normal(pose[2], self.p.placement_spread_rad, n)),
            ])
        self.weights = np.full(n, 1.0 / n)
        self.w_slow = 0.0
        self.w_fast = 0.0
        self.last_odometry: tuple[float, float, float] | None = None
        self.trial_key: tuple[int, int] | None = None
        self.tick = -1
        self.kickoff_heading = None if pose is None else pose[2]  # where the IMU's yaw of 0 points
        self.imu_yaw: float | None = None
        self.gate = OutlierGate(self.p.outlier_gate_sigma, self.p.outlier_patience)
        self.odometry_at: dict[int, tuple[float, float, float]] = {}  # by tick, with camera_latency_ticks
        self._trig_key: bytes | None = None  # the headings of _trig (see _cos_sin)
        self._trig: tuple[np.ndarray, np.ndarray] = (np.empty(0), np.empty(0))

    def step(
        self,
        percepts: Percepts | None = None,
        odometry: Odometry | None = None,
        referee: Referee | None = None,
        imu: Imu | None = None,
    ) -> Pose:
        if referee is not None:
            self.follow_referee(referee)
        if imu is not None:
            self.imu_yaw = imu.yaw_rad
        if odometry is not None:
            self.tick = max(self.tick, odometry.tick)
            self._motion_update(odometry)
        if percepts is not None:
            self.tick = max(self.tick, percepts.tick)
            if percepts.goalposts:
                observed = np.array([(g.x_m, g.y_m) for g in percepts.goalposts])
                then = self.odometry_at.get(percepts.tick - self.p.camera_latency_ticks)
                if self.p.camera_latency_ticks and then and self.last_odometry:
                    observed = seen_from_now(observed, then, self.last_odometry)
                sides = np.array([g.side for g in percepts.goalposts])
                self._measurement_update(observed, sides)
        return self.estimate()

    # --- the filter -----------------------------------------------------------------------------

    def follow_referee(self, referee: Referee | None) -> None:
        """Start from this robot's placement when ``referee`` is of another trial than the last."""
        if referee is not None and (referee.seed, referee.trial) != self.trial_key:
            self.start_trial(referee)

    def start_trial(self, referee: Referee | None) -> None:
        """Start ``referee``'s trial from this robot's placement in it, with the particles and the
        generator that the trial's seed gives: the same trial started again (the simulator
        restarted it) is played from the same filter."""
        if referee is None:
            return
        mine = [p for p in referee.placements if p.team == self.team and p.robot == self.robot]
        if not mine:
            return
        place = mine[0]
        self.reset(hash_seed(referee.seed, referee.trial, self.robot), (place.x_m, place.y_m, place.theta_rad))
        self.trial_key = (referee.seed, referee.trial)

    def _motion_update(self, odometry: Odometry) -> None:
        now = (odometry.x_m, odometry.y_m, odometry.theta_rad)
        before, self.last_odometry = self.last_odometry, now
        if self.p.camera_latency_ticks:
            self.odometry_at[odometry.tick] = now
            if len(self.odometry_at) > 2 * self.p.camera_latency_ticks + 2:
                del self.odometry_at[next(iter(self.odometry_at))]  # the oldest
        if before is None:
            return
        dx, dy, dtheta = relative_motion(before, now)
        walked = math.hypot(dx, dy)
        if walked > self.p.odometry_jump_m:
            return
        n = len(self.particles)
        sigma_m = self.p.odometry_trans_ratio * walked + self.p.odometry_floor_m
        sigma_rad = (self.p.odometry_rot_ratio * abs(dtheta) + self.p.odometry_rot_per_m * walked
                     + self.p.odometry_floor_rad)
        noise = self.rng.standard_normal((3, n))
        ndx = dx + sigma_m * noise[0]
        ndy = dy + sigma_m * noise[1]
        ndt = dtheta + sigma_rad * noise[2]
        x, y, theta = self.particles[:, 0], self.particles[:, 1], self.particles[:, 2]
        c, s = self._cos_sin(theta)
        x += c * ndx - s * ndy  # in place, through the views
        y += s * ndx + c * ndy
        self.particles[:, 2] = wrap_array(theta + ndt)

    def _cos_sin(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``np.cos(theta), np.sin(theta)`` of the particles' headings, kept from the last call
        while the headings are the same: the estimate ends a step with them and the next
        motion update starts from them. Compared by value, so no change of the particles,
        wherever it is made, can be missed."""
        key = theta.tobytes()
        if key != self._trig_key:
            self._trig_key, self._trig = key, (np.cos(theta), np.sin(theta))
        return self._trig

    def field_heading(self) -> float | None:
        """The heading the IMU's yaw gives in the field frame, if the trial began at a placement."""
        if self.kickoff_heading is None or self.imu_yaw is None:
            return None
        return self.kickoff_heading + self.imu_yaw

    def _believed(self, observed: np.ndarray, sides: np.ndarray):
        """The posts to weigh the particles by, their sides and the particles' log-likelihoods:
        all of them as seen by default; without the outliers (gated on the sides as seen, so a
        false post does not name a real one) and with unidentified pairs named, when asked."""
        per_post = None
        if self.p.reject_outliers:
            per_post = post_log_likelihoods(self.particles, observed, sides, self.p.range_sigma_ratio,
                                            self.p.range_sigma_floor_m, self.p.bearing_sigma_rad)
            keep = self.gate.believed(per_post, self.weights)
            observed, sides, per_post = observed[keep], sides[keep], per_post[:, keep]
        if self.p.unidentified_pairs and len(observed) > 1:
            named = paired_sides(observed, sides, self.p.pair_tolerance_m)
            if (named != sides).any():
                sides, per_post = named, None
        if per_post is not None:
            return observed, sides, per_post.sum(axis=1)
        return observed, sides, log_likelihood(self.particles, observed, sides, self.p.range_sigma_ratio,
                                               self.p.range_sigma_floor_m, self.p.bearing_sigma_rad)

    def _measurement_update(self, observed: np.ndarray, sides: np.ndarray) -> None:
        observed, sides, ll = self._believed(observed, sides)
        if not len(observed):
            return
        # The per-observation geometric mean keeps the averages comparable when more posts are seen.
        w_avg = float(self.weights @ np.exp(ll / len(observed)))
        if self.w_slow == 0.0:
            self.w_slow = self.w_fast = w_avg
        self.w_slow += self.p.alpha_slow * (w_avg - self.w_slow)
        self.w_fast += self.p.alpha_fast * (w_avg - self.w_fast)

        heading = self.field_heading() if self.p.imu_heading else None
        if heading is not None:  # after the averages: they judge the posts, not the IMU
            ll = ll + heading_log_weight(self.particles[:, 2], heading, self.p.imu_heading_tolerance_rad,
                                         self.p.imu_heading_sigma_rad)
        w = self.weights * np.exp(ll - ll.max())
        total = w.sum()
        self.weights = w / total if total > 0 and np.isfinite(total) else np.full_like(w, 1 / len(w))
        ratio = self.w_fast / (self.p.injection_ratio * self.w_slow)
        injection = min(self.p.max_injection, max(0.0, 1.0 - ratio))
        ess = 1.0 / float(self.weights @ self.weights)
        if ess < self.p.resample_ess_ratio * len(self.weights) or injection > 0.0:
            self._resample(lost=injection > 0.0)
            self._inject(int(round(injection * len(self.particles))), observed, sides)

    def _resample(self, lost: bool) -> None:
        """Low-variance resampling, to the count :meth:`_count` gives."""
        held = len(self.weights)
        offset = self.rng.random()
        cdf = np.cumsum(self.weights)
        n = self._count(offset, cdf, lost) if self.p.adaptive else held
        index = np.searchsorted(cdf, (offset + np.arange(n)) / n)
        self.particles = self.particles[np.minimum(index, held - 1)]
        self.weights = np.full(n, 1.0 / n)

    def _count(self, offset: float, cdf: np.ndarray, lost: bool) -> int:
        """KLD-sampling's count, from the bins of a draw of ``particles`` on the same offset.

        Fox counts the bins of the samples drawn so far and stops at the bound; a draw of the
        ceiling occupies, in expectation, at least as many bins as a smaller one, so this count
        errs towards more particles. It draws nothing from the generator.
        """
        if lost:
            return self.p.particles
        ceiling = self.p.particles
        index = np.searchsorted(cdf, (offset + np.arange(ceiling)) / ceiling)
        drawn = self.particles[np.minimum(index, len(cdf) - 1)]
        return kld_count(drawn, self.p.particles_min, ceiling, self.p.kld_epsilon, self._kld_z,
                         self.p.kld_bin_m, self.p.kld_bin_rad)

    def _inject(self, count: int, observed: np.ndarray, sides: np.ndarray) -> None:
        if count == 0:
            return
        if self.p.guided_resetting:
            fresh = self._guided_poses(count, observed, sides)
        else:
            fresh = poses_explaining(self.rng, count, observed, sides, self.p.reset_noise_m, self.p.reset_noise_rad)
        slots = self.rng.choice(len(self.particles), size=count, replace=False)
        self.particles[slots] = fresh

    def _guided_poses(self, count: int, observed: np.ndarray, sides: np.ndarray) -> np.ndarray:
        return guided_poses(self.rng, count, observed, sides, self.field_heading(), self.p)

    def estimate(self) -> Pose:
        """The mean of the densest cluster of particles, with the spread of the whole cloud.

        The cluster is found on a grid of ``cluster_radius_m`` cells: the 3 x 3 block of cells
        holding the most weight, then the particles within the radius of that block's mean.
        """
        # Called on every step: written for few numpy calls (their overhead, not the arithmetic
        # on 500 particles, is what costs).
        pts, w = self.particles, self.weights
        xs, ys = pts[:, 0], pts[:, 1]
        in_block = self._grid.densest_block(xs, ys, w)
        cx, cy = (w * in_block) @ pts[:, :2] / max(float(w @ in_block), 1e-300)
        cell = self.p.cluster_radius_m
        wm = w * (((xs - cx) ** 2 + (ys - cy) ** 2) <= cell * cell)
        total = float(wm.sum())
        wm = wm / total if total > 0 else w
        cos, sin = self._cos_sin(pts[:, 2])
        x, y = float(wm @ xs), float(wm @ ys)
        theta = math.atan2(float(wm @ sin), float(wm @ cos))

        mean_x, mean_y = w @ pts[:, :2]
        spread_m = math.sqrt(float(w @ ((xs - mean_x) ** 2 + (ys - mean_y) ** 2)))
        resultant = math.hypot(float(w @ sin), float(w @ cos))
        spread_rad = math.sqrt(max(0.0, -2.0 * math.log(max(resultant, 1e-12))))
        return Pose(tick=self.tick, x_m=x, y_m=y, theta_rad=theta,
                    spread_m=spread_m, spread_rad=spread_rad)


def hash_seed(*parts: int) -> int:
    """A seed derived from several integers (seed, trial, robot), stable across runs."""
    return int(np.random.SeedSequence([abs(int(p)) for p in parts]).generate_state(1)[0])


class LocalizationInputs(msgspec.Struct):
    tick: int
    percepts: Percepts
    odometry: Odometry | None = None


class LocalizationImuInputs(LocalizationInputs):
    imu: Imu | None = None


class LocalizationOutputs(msgspec.Struct):
    pose: Pose


def make_role(ctx: RoleContext) -> Role:
    """Localization under the node shell: steps on each percepts message, with that tick's
    odometry; each trial starts from the referee's placement of this robot."""
    localization = Localization(ctx.team, ctx.robot, params_of("localization", ctx.params, LocalizationParams))

    inputs = {
        "percepts": Input(keys.data_key(ctx.team, ctx.robot, "vision", "percepts"), Percepts),
        "odometry": same_tick(keys.sim_key(ctx.team, ctx.robot, "odometry"), Odometry),
    }
    reads = LocalizationInputs
    if localization.p.imu_heading or localization.p.guided_resetting:  # the IMU, only if used
        inputs["imu"] = same_tick(keys.sim_key(ctx.team, ctx.robot, "imu"), Imu)
        reads = LocalizationImuInputs

    def step(inputs: LocalizationInputs) -> LocalizationOutputs:
        pose = localization.step(inputs.percepts, inputs.odometry, imu=getattr(inputs, "imu", None))
        pose.tick = inputs.tick
        return LocalizationOutputs(pose)

    return Role(
        name="localization", step=step, reads=reads, reset=localization.start_trial, inputs=inputs,
        outputs={"pose": Output(keys.data_key(ctx.team, ctx.robot, "localization", "pose"), Pose)},
        trigger=OnTick("percepts"),
    )


if __name__ == "__main__":
    raise SystemExit(main(make_role))
