"""One trial of a scenario: reset, then play tick by tick until the referee ends it.

The contract is Gymnasium's: :meth:`Trial.reset` places everything and returns the first
observation; :meth:`Trial.step` takes every robot's ``Command`` and ``Head`` for the tick and
returns the next observation (the sensors of every present robot, the truth and the referee). A
control tick is ``SUBSTEPS`` physics steps.

Randomness comes only from ``(seed, trial, robot)``: each robot has its own generators for gait,
kick, falls, camera and proprioception, and the placement perturbation has its own, so the same
seed gives the same trajectory bit for bit, an absent robot does not change what the others draw,
and the vision noise factor changes only the size of the camera noise. A perception profile
(:mod:`sim_bridge.perception`; the scenario's, unless one is given) draws what it adds from two
more generators per robot, so the clean profile plays exactly as the ideal simulator.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Mapping
from typing import NamedTuple

import numpy as np

from cross import messages
from cross.messages import BallState, Camera, Command, Head, Imu, Odometry, RobotState, Truth
from sim_bridge import camera, collisions, gait, humanoid
from sim_bridge.camera_frames import Frame, FramePipeline
from sim_bridge.constants import (
    CONTROL_DT_S,
    FALLEN_HEIGHT_M,
    ROBOT_CAPSULE_TOP_M,
    SUBSTEPS,
)
from sim_bridge.perception import Perception, resolve
from sim_bridge.proprioception import Proprioception
from sim_bridge.referee import Outcome, TrialReferee
from sim_bridge.robot import SimRobot
from sim_bridge.scenario import Placement, Scenario
from sim_bridge.world import BallSample, Client, World

IDLE = Command()
GOALPOST_AIM_Z_M = 0.3  # rays aim below the camera and above the ball
ROBOT_AIM_Z_M = ROBOT_CAPSULE_TOP_M / 2
# Robots this close to the ball move smoothly through the physics steps of a tick (they may touch
# it); the others jump once per tick, which is cheaper and invisible to the ball.
SMOOTH_NEAR_BALL_M = 0.3


def seed_sequence(seed: int, trial: int, team: str = "", robot: int = 0) -> np.random.SeedSequence:
    """The seed of one robot's randomness in one trial; ``team=""`` is the trial's own stream."""
    return np.random.SeedSequence([seed, trial, zlib.crc32(team.encode()), robot])


class Observation(NamedTuple):
    """What one tick produced; sensor dicts are keyed ``"<team>/<robot>"`` for present robots."""

    tick: int
    sim_time_s: float
    cameras: dict[str, Camera]
    imus: dict[str, Imu]
    odometries: dict[str, Odometry]
    truth: Truth
    referee: messages.Referee


class Trial:
    """A scenario played once; use as a context manager (it owns a PyBullet client).

    ``first_tick`` numbers this trial's first observation (the bridge counts ticks across
    trials); ``absent`` lists robots (``"red/1"``) left out of the world; ``vision_noise`` scales
    the camera's noise; ``perception`` is the profile (default: the scenario's, at its scale);
    ``limbs``: the humanoids' visual limbs, posed every tick (:mod:`sim_bridge.humanoid`);
    ``physics``: a physics client to build the world on (one kept across a launch's trials), or
    None for one of the trial's own.
    """

    def __init__(self, scenario: Scenario, seed: int, trial: int, *, absent: frozenset[str] = frozenset(),
                 vision_noise: float = 1.0, first_tick: int = 0, perception: Perception | None = None,
                 limbs: bool = False, physics: Client | None = None) -> None:
        self.scenario = scenario
        self.physics = physics
        self.limbs = limbs
        self.perception = resolve(scenario.perception, scenario.perception_scale) if perception is None else perception
        self.seed = seed
        self.trial = trial
        self.absent = absent
        self.vision_noise = vision_noise
        self.first_tick = first_tick
        self.world: World | None = None
        self.robots: list[SimRobot] = []
        self.tick = first_tick
        self.sim_time_s = 0.0
        self._senses: list[Proprioception] = []
        self._camera_rngs: list[np.random.Generator] = []
        self._phantom_rngs: list[np.random.Generator] = []
        self._frames = FramePipeline(self.perception, first_tick)
        self._joints: dict[int, list[float]] = {}
        self._posts: list[tuple[float, float]] = []
        self._contacts: set[tuple[int, int]] = set()
        self._referee = TrialReferee(scenario.attacking_team, scenario.time_limit_s)
        self._placements = [_nominal(p) for p in scenario.robots if p.key not in absent]

    def __enter__(self) -> Trial:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self.world is not None:
            self.world.close()
            self.world = None

    @property
    def outcome(self) -> Outcome | None:
        return self._referee.outcome

    def reset(self) -> Observation:
        """Build the world, place robots and ball with this trial's perturbation, start the clock."""
        self.close()
        self.world = world = World(self.physics)
        scenario = self.scenario
        perturb = scenario.perturbation
        placement_rng = np.random.default_rng(seed_sequence(self.seed, self.trial))
        self.robots, self._senses, self._camera_rngs, self._phantom_rngs = [], [], [], []
        for placement in scenario.robots:
            dx, dy = placement_rng.uniform(-perturb.position_m, perturb.position_m, 2)
            dtheta = placement_rng.uniform(-perturb.heading_rad, perturb.heading_rad)
            if placement.key in self.absent:
                continue
            self._add_robot(placement, float(dx), float(dy), float(dtheta))
        bx, by = placement_rng.uniform(-perturb.ball_m, perturb.ball_m, 2)
        world.place_ball(scenario.ball.x_m + float(bx), scenario.ball.y_m + float(by))
        self._joints = {}
        for robot in self.robots:
            self._pose_joints(robot)
        self._posts = [(post.x_m, post.y_m) for post in world.goalposts]
        self._contacts = set()
        self._frames = FramePipeline(self.perception, self.first_tick)
        self._referee = TrialReferee(scenario.attacking_team, scenario.time_limit_s)
        self.tick = self.first_tick
        self.sim_time_s = 0.0
        self._ball = world.ball_sample()
        return self._observe("initial")

    def _add_robot(self, placement: Placement, dx_m: float, dy_m: float, dtheta_rad: float) -> None:
        """Put one robot in the world at its perturbed placement, with its own generators."""
        world = self.world
        assert world is not None
        # children 5 and 6 are the profile's: the first five draw as they did before profiles
        gait_ss, kick_ss, fall_ss, camera_ss, sense_ss, phantom_ss, slip_ss = seed_sequence(
            self.seed, self.trial, placement.team, placement.robot).spawn(7)
        body = world.add_robot(placement.team, self.limbs)
        robot = SimRobot(
            team=placement.team, number=placement.robot, body=body,
            x_m=placement.x_m + dx_m, y_m=placement.y_m + dy_m,
            theta_rad=camera.wrap(placement.theta_rad + dtheta_rad),
            gait_rng=np.random.default_rng(gait_ss), kick_rng=np.random.default_rng(kick_ss),
            fall_rng=np.random.default_rng(fall_ss),
        )
        world.pose_robot(body, robot.x_m, robot.y_m, robot.theta_rad, fallen=False)
        self.robots.append(robot)
        self._camera_rngs.append(np.random.default_rng(camera_ss))
        self._phantom_rngs.append(np.random.default_rng(phantom_ss))
        self._senses.append(Proprioception(np.random.default_rng(sense_ss), self.perception,
                                           np.random.default_rng(slip_ss)))

    def step(self, commands: Mapping[str, Command], heads: Mapping[str, Head]) -> Observation:
        """Play one control tick; robots without a command this tick stand still.

        After the referee has ended the trial, the world no longer moves.
        """
        assert self.world is not None, "reset() first"
        if self.outcome is not None:
            return self._observe("finished")
        world, ball, attackers = self.world, self._ball, self.scenario.attacking_team
        kicked: tuple[float, float] | None = None
        defender_struck = False
        for robot, sense in zip(self.robots, self._senses):
            robot.turn_head(heads.get(robot.key), CONTROL_DT_S)
            swinging = robot.swing is not None
            struck = robot.act(commands.get(robot.key, IDLE), ball.x_m, ball.y_m, CONTROL_DT_S)
            if robot.swing is not None and not swinging:
                sense.kicked()
            if struck is not None:
                kicked = struck
                defender_struck |= robot.team != attackers
        for robot, sense in zip(self.robots, self._senses):
            sense.update(robot.executed, CONTROL_DT_S)
        before = [(robot.x_m, robot.y_m, robot.theta_rad) for robot in self.robots]
        self._move_robots()
        if kicked is not None:
            world.roll_ball(*kicked)
        self._step_physics(before, ball)
        self.tick += 1
        self.sim_time_s = (self.tick - self.first_tick) * CONTROL_DT_S
        self._ball = ball = world.ball_sample()
        defenders = [math.hypot(r.x_m - ball.x_m, r.y_m - ball.y_m)
                     for r in self.robots if r.team != attackers and not r.fallen]
        self._referee.judge(self.sim_time_s, ball.x_m, ball.y_m, defenders, defender_struck)
        return self._observe("playing" if self.outcome is None else "finished")

    def _move_robots(self) -> None:
        """Walk every robot by its executed velocity, then resolve contacts and falls."""
        if not self.robots:
            return
        for robot in self.robots:
            robot.x_m, robot.y_m, robot.theta_rad = gait.advance_pose(
                robot.x_m, robot.y_m, robot.theta_rad, robot.executed, CONTROL_DT_S)
            robot.theta_rad = camera.wrap(robot.theta_rad)
        positions = [(robot.x_m, robot.y_m) for robot in self.robots]
        velocities = [robot.field_velocity() for robot in self.robots]
        pairs = collisions.contact_pairs(positions)
        for i, j in sorted(pairs - self._contacts):
            chance = collisions.fall_probability(collisions.closing_speed(positions, velocities, i, j),
                                                 self.perception.fall_p_per_collision)
            for k in (i, j):
                # every robot of a new pair draws, fallen or not, so draws do not depend on history
                if self.robots[k].fall_rng.random() < chance and not self.robots[k].fallen:
                    self.robots[k].fall()
        self._contacts = pairs
        for robot, (x, y) in zip(self.robots, collisions.separate(positions, pairs, self._posts)):
            robot.x_m, robot.y_m = x, y

    def _step_physics(self, before: list[tuple[float, float, float]], ball: BallSample) -> None:
        world = self.world
        assert world is not None
        smooth = []
        for robot, start in zip(self.robots, before):
            near = math.hypot(start[0] - ball.x_m, start[1] - ball.y_m) < SMOOTH_NEAR_BALL_M
            if near and not robot.fallen:
                smooth.append((robot, start))
            else:
                world.pose_robot(robot.body, robot.x_m, robot.y_m, robot.theta_rad, robot.fallen)
            self._pose_joints(robot)
        for substep in range(1, SUBSTEPS + 1):
            share = substep / SUBSTEPS
            for robot, (x0, y0, theta0) in smooth:
                world.pose_robot(robot.body, x0 + (robot.x_m - x0) * share, y0 + (robot.y_m - y0) * share,
                                 theta0 + camera.wrap(robot.theta_rad - theta0) * share, fallen=False)
            world.step()

    def _pose_joints(self, robot: SimRobot) -> None:
        """Set the visual joints that changed since the last tick."""
        if not self.limbs:
            return
        swing = robot.swing
        angles = humanoid.joint_angles(robot.pan_rad, robot.tilt_rad,
                                       None if swing is None else swing.elapsed_s,
                                       swing is not None and swing.left_leg)
        last = self._joints.get(robot.body)
        if last != angles:
            assert self.world is not None
            for index, angle in enumerate(angles):
                if last is None or last[index] != angle:
                    self.world.set_joint(robot.body, index, angle)
            self._joints[robot.body] = angles

    def _targets(self) -> list[camera.Target]:
        world = self.world
        assert world is not None
        ball = self._ball
        targets = [camera.Target("ball", world.ball, ball.x_m, ball.y_m, ball.z_m)]
        for robot in self.robots:
            if robot.fallen:  # the body lies forward: aim at its middle
                reach = ROBOT_CAPSULE_TOP_M / 2
                targets.append(camera.Target(
                    "robot", robot.body, robot.x_m + reach * math.cos(robot.theta_rad),
                    robot.y_m + reach * math.sin(robot.theta_rad), FALLEN_HEIGHT_M, team=robot.team))
            else:
                targets.append(camera.Target("robot", robot.body, robot.x_m, robot.y_m, ROBOT_AIM_Z_M, team=robot.team))
        identified = self.perception.posts_identified
        targets += [camera.Target("goalpost", post.body, post.x_m, post.y_m, GOALPOST_AIM_Z_M,
                                  side=post.side if identified else 0)
                    for post in world.goalposts]
        return targets

    def _observe(self, state: str) -> Observation:
        world = self.world
        assert world is not None
        tick = self.tick
        cameras, imus, odometries = {}, {}, {}
        for robot, sense, frame in zip(self.robots, self._senses, self._camera_frames(tick)):
            cameras[robot.key] = Camera(tick=tick, head_pan_rad=frame.pan_rad, head_tilt_rad=frame.tilt_rad,
                                        detections=frame.detections)
            imus[robot.key] = sense.imu(tick, 0, robot.fallen)
            odometries[robot.key] = sense.odometry(tick, 0)
        ball = self._ball
        truth = Truth(
            tick=tick, sim_time_s=self.sim_time_s,
            ball=BallState(x_m=ball.x_m, y_m=ball.y_m, vx_mps=ball.vx_mps, vy_mps=ball.vy_mps),
            robots=[RobotState(team=r.team, robot=r.number, x_m=r.x_m, y_m=r.y_m, theta_rad=r.theta_rad,
                               fallen=r.fallen) for r in self.robots],
        )
        outcome = self.outcome
        referee = messages.Referee(
            tick=tick, state=state, scenario=self.scenario.name, seed=self.seed, trial=self.trial,
            outcome="" if outcome is None else outcome.kind,
            t_outcome_s=0.0 if outcome is None else outcome.t_s,
            attacking_team=self.scenario.attacking_team, placements=self._placements,
        )
        return Observation(tick, self.sim_time_s, cameras, imus, odometries, truth, referee)

    def _camera_frames(self, tick: int) -> list[Frame]:
        """Every robot's frame delivered at ``tick``: taken now (clean), or taken on the profile's
        period and delivered after its latency, with its phantoms (empty while none is due)."""
        world, frames, perception = self.world, self._frames, self.perception
        assert world is not None
        if frames.takes_frame(tick):
            viewers = [camera.Viewer(r.body, r.x_m, r.y_m, r.theta_rad + r.pan_rad,
                                     r.executed.omega_rps + r.pan_rate_rps) for r in self.robots]
            seen = camera.observe(viewers, self._targets(), world.first_hits, self._camera_rngs,
                                  self.vision_noise, perception)
            if frames.has_phantoms:
                seen = [found + frames.phantoms(rng) for found, rng in zip(seen, self._phantom_rngs)]
            taken = [Frame(r.pan_rad, r.tilt_rad, found) for r, found in zip(self.robots, seen)]
            if perception.latency_ticks == 0:
                return taken
            frames.take(tick, taken)
        return frames.due(tick) or [Frame(r.pan_rad, r.tilt_rad, []) for r in self.robots]


def _nominal(placement: Placement) -> RobotState:
    return RobotState(team=placement.team, robot=placement.robot, x_m=placement.x_m, y_m=placement.y_m,
                      theta_rad=placement.theta_rad)

