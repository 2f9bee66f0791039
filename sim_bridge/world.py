"""The PyBullet world: a headless client, the field, KidSize goals with posts, the ball, stepping.

One ``World`` is one ``DIRECT`` physics client: worlds are independent, so tests and trials can
hold several in one process. Robots are kinematic bodies (see ``humanoid``): the world moves them
where the walk model says and the only dynamic body is the ball, which rolls, bounces off robots,
posts and nets, and is slowed by rolling friction.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

from sim_bridge.results_stream import stdout_to_stderr


# PyBullet prints banners on stdout, which carries the bridge's and the bench's results
with stdout_to_stderr():
    import pybullet

from sim_bridge import humanoid
from sim_bridge.constants import (
    BALL_LATERAL_FRICTION,
    BALL_MASS_KG,
    BALL_RADIUS_M,
    BALL_RESTITUTION,
    BALL_ROLLING_FRICTION,
    BALL_SPINNING_FRICTION,
    GOAL_DEPTH_M,
    GOAL_HEIGHT_M,
    GOAL_NET_THICKNESS_M,
    GOAL_WIDTH_M,
    GOALPOST_RADIUS_M,
    GRAVITY_MPS2,
    GROUND_FRICTION,
    HALF_LENGTH_M,
    PHYSICS_HZ,
)


class Client:
    """PyBullet's functions bound to one physics client (like ``BulletClient``, whose per-call
    ``functools.partial`` costs more than some of the calls themselves)."""

    def __init__(self, client_id: int) -> None:
        self.id = client_id

    def __getattr__(self, name: str):
        function = getattr(pybullet, name)
        bound = functools.partial(function, physicsClientId=self.id)
        setattr(self, name, bound)
        return bound


def connect() -> Client:
    """A new physics client without a GUI (``pybullet.DIRECT``), closed by ``disconnect()``."""
    with stdout_to_stderr():
        return Client(pybullet.connect(pybullet.DIRECT))


class Goalpost(NamedTuple):
    """A post as the camera reports it: ``side`` +1 is the left post seen from the field centre."""

    body: int
    x_m: float
    y_m: float
    side: int


class BallSample(NamedTuple):
    x_m: float
    y_m: float
    z_m: float
    vx_mps: float
    vy_mps: float


def goalpost_positions() -> list[tuple[float, float, int]]:
    """(x, y, side) of the four posts; a post's centre sits on the goal line, outside the mouth."""
    inner = GOAL_WIDTH_M / 2 + GOALPOST_RADIUS_M
    return [
        (HALF_LENGTH_M, inner, +1), (HALF_LENGTH_M, -inner, -1),
        (-HALF_LENGTH_M, -inner, +1), (-HALF_LENGTH_M, inner, -1),
    ]


class World:
    """A field with two goals and a ball; robots are added with :meth:`add_robot`."""

    def __init__(self, client: Client | None = None) -> None:
        """A world on a new physics client of its own, or on ``client`` emptied first
        (``resetSimulation``), which the world leaves open: a world built on a used client plays
        exactly as on a new one (tests/sim_bridge/test_trial.py), and a trial's start on a kept
        client costs about a quarter of its start on a new one, tens of milliseconds less
        (tests/processes/world_build_probe.py)."""
        self._owns_client = client is None
        if client is None:
            client = connect()
        else:
            client.resetSimulation()
        self.client = client
        client.setGravity(0, 0, -GRAVITY_MPS2)
        client.setTimeStep(1.0 / PHYSICS_HZ)
        # fixed solver settings: the trajectory must not depend on anything but the inputs
        client.setPhysicsEngineParameter(fixedTimeStep=1.0 / PHYSICS_HZ, numSubSteps=0, deterministicOverlappingPairs=1)
        self.ground = client.createMultiBody(0, client.createCollisionShape(pybullet.GEOM_PLANE))
        client.changeDynamics(self.ground, -1, lateralFriction=GROUND_FRICTION)
        self.goalposts = [self._post(x, y, side) for x, y, side in goalpost_positions()]
        self.nets = [self._net(+1), self._net(-1)]
        self.ball = client.createMultiBody(
            BALL_MASS_KG, client.createCollisionShape(pybullet.GEOM_SPHERE, radius=BALL_RADIUS_M),
            basePosition=(0, 0, BALL_RADIUS_M),
        )
        client.changeDynamics(
            self.ball, -1, lateralFriction=BALL_LATERAL_FRICTION, rollingFriction=BALL_ROLLING_FRICTION,
            spinningFriction=BALL_SPINNING_FRICTION, restitution=BALL_RESTITUTION,
            linearDamping=0.0, angularDamping=0.0,
        )

    def close(self) -> None:
        """Disconnect the physics client, if it is the world's own."""
        if self._owns_client:
            self.client.disconnect()

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _post(self, x_m: float, y_m: float, side: int) -> Goalpost:
        shape = self.client.createCollisionShape(pybullet.GEOM_CYLINDER, radius=GOALPOST_RADIUS_M, height=GOAL_HEIGHT_M)
        body = self.client.createMultiBody(0, shape, basePosition=(x_m, y_m, GOAL_HEIGHT_M / 2))
        self.client.changeDynamics(body, -1, restitution=0.5)
        return Goalpost(body, x_m, y_m, side)

    def _net(self, sign: int) -> int:
        """Back and side nets of the goal at ``x = sign * 4.5`` as thin static walls."""
        half_t = GOAL_NET_THICKNESS_M / 2
        half_h = GOAL_HEIGHT_M / 2
        back_x = sign * (HALF_LENGTH_M + GOAL_DEPTH_M + half_t)
        side_x = sign * (HALF_LENGTH_M + GOAL_DEPTH_M / 2)
        side_y = GOAL_WIDTH_M / 2 + GOALPOST_RADIUS_M + half_t
        boxes = [
            ((half_t, GOAL_WIDTH_M / 2 + GOALPOST_RADIUS_M, half_h), (back_x, 0.0, half_h)),
            ((GOAL_DEPTH_M / 2, half_t, half_h), (side_x, side_y, half_h)),
            ((GOAL_DEPTH_M / 2, half_t, half_h), (side_x, -side_y, half_h)),
        ]
        shape = self.client.createCollisionShapeArray(
            [pybullet.GEOM_BOX] * 3, halfExtents=[half for half, _ in boxes],
            collisionFramePositions=[centre for _, centre in boxes],
        )
        body = self.client.createMultiBody(0, shape)
        # nets absorb the ball rather than bounce it back onto the field
        self.client.changeDynamics(body, -1, restitution=0.1, lateralFriction=1.0)
        return body

    def add_robot(self, team: str, limbs: bool) -> int:
        """Add a humanoid of ``team`` (with its visual ``limbs`` or not) and return its body id."""
        return humanoid.build_humanoid(self.client, team, limbs)

    def pose_robot(self, body: int, x_m: float, y_m: float, theta_rad: float, fallen: bool) -> None:
        """Move a kinematic robot (no velocity: the ball is pushed by penetration recovery)."""
        position, orientation = humanoid.base_pose(x_m, y_m, theta_rad, fallen)
        self.client.resetBasePositionAndOrientation(body, position, orientation)

    def set_joint(self, body: int, index: int, angle_rad: float) -> None:
        """Set a visual joint of a robot (kinematically: no motor, no velocity)."""
        self.client.resetJointState(body, index, angle_rad)

    def place_ball(self, x_m: float, y_m: float) -> None:
        self.client.resetBasePositionAndOrientation(self.ball, (x_m, y_m, BALL_RADIUS_M), (0, 0, 0, 1))
        self.client.resetBaseVelocity(self.ball, (0, 0, 0), (0, 0, 0))

    def roll_ball(self, vx_mps: float, vy_mps: float) -> None:
        """Set the ball rolling (without slipping) at this ground velocity, as a kick does."""
        self.client.resetBaseVelocity(
            self.ball, (vx_mps, vy_mps, 0.0), (-vy_mps / BALL_RADIUS_M, vx_mps / BALL_RADIUS_M, 0.0)
        )

    def ball_sample(self) -> BallSample:
        (x, y, z), _ = self.client.getBasePositionAndOrientation(self.ball)
        (vx, vy, _), _ = self.client.getBaseVelocity(self.ball)
        return BallSample(x, y, z, vx, vy)

    def first_hits(self, starts: list[tuple[float, float, float]], ends: list[tuple[float, float, float]]) -> list[int]:
        """One batched ray test: the body id each ray hits first, -1 for none."""
        if not starts:
            return []
        return [hit[0] for hit in self.client.rayTestBatch(starts, ends)]

    def step(self) -> None:
        """Advance the physics by one fixed step of 1/PHYSICS_HZ s."""
        self.client.stepSimulation()

