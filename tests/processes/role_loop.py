"""A kinematic closed loop for testing planning and strategies without the simulator.

A robot integrates the commands of the control step exactly; the ball rolls with exponential
decay and is kicked when it is in the simulated foot's kick zone. Percepts are exact (no noise):
these tests are about the geometry of the plans, not about perception.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from cross.messages import BallPercept, Command, Odometry, Percepts, Pose, RobotPercept
from processes.field import to_robot, wrap

DT = 0.05
KICK_ZONE = (0.13, 0.35, math.radians(30))


@dataclass
class KinematicWorld:
    pose: list[float]
    ball: list[float] | None = None
    ball_v: list[float] = field(default_factory=lambda: [0.0, 0.0])
    obstacles: list[tuple[float, float]] = field(default_factory=list)
    kicks: list[tuple[float, float]] = field(default_factory=list)  # ball velocity given by each kick
    tick: int = 0

    def percepts(self) -> Percepts:
        p = tuple(self.pose)
        ball = None
        if self.ball is not None:
            bx, by = to_robot(p, *self.ball)
            ball = BallPercept(x_m=bx, y_m=by)
        robots = [RobotPercept(x_m=x, y_m=y, team="red") for x, y in (to_robot(p, *o) for o in self.obstacles)]
        return Percepts(tick=self.tick, ball=ball, robots=robots)

    def localization(self) -> Pose:
        return Pose(tick=self.tick, x_m=self.pose[0], y_m=self.pose[1], theta_rad=self.pose[2])

    def odometry(self) -> Odometry:
        return Odometry(tick=self.tick, x_m=self.pose[0], y_m=self.pose[1], theta_rad=self.pose[2])

    def apply(self, cmd: Command) -> None:
        x, y, th = self.pose
        if cmd.kick_speed_mps > 0 and self.ball is not None:
            bx, by = to_robot(tuple(self.pose), *self.ball)
            d, b = math.hypot(bx, by), math.atan2(by, bx)
            if KICK_ZONE[0] <= d <= KICK_ZONE[1] and abs(b) <= KICK_ZONE[2]:
                heading = th + cmd.kick_direction_rad
                self.ball_v = [cmd.kick_speed_mps * math.cos(heading), cmd.kick_speed_mps * math.sin(heading)]
                self.kicks.append(tuple(self.ball_v))
        c, s = math.cos(th), math.sin(th)
        self.pose = [x + (c * cmd.vx_mps - s * cmd.vy_mps) * DT,
                     y + (s * cmd.vx_mps + c * cmd.vy_mps) * DT,
                     wrap(th + cmd.omega_rps * DT)]
        if self.ball is not None:
            self.ball = [self.ball[0] + self.ball_v[0] * DT, self.ball[1] + self.ball_v[1] * DT]
            decay = math.exp(-0.5 * DT)
            self.ball_v = [self.ball_v[0] * decay, self.ball_v[1] * decay]
        self.tick += 1
