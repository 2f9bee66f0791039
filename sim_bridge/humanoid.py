"""The kid-size humanoid body: a PyBullet multibody generated from a link table.

Only the torso collides: one capsule of radius ``ROBOT_RADIUS_M`` from the ground to
``ROBOT_CAPSULE_TOP_M``, which the ball bounces off, rays stop at, and which lies on the ground
when the robot has fallen. Head (pan, tilt; the camera sits in it), arms and legs are optional
visual links (``sim.limbs``, off by default: no camera image is rendered, so play does not need
them, and a physics step costs twice with them) whose joints are set kinematically every control
tick; their centres of mass sit on their joint axes and their motors are off, so gravity does
not move them between ticks. Measured on four robots: joint motors made a physics step 5x
slower, and each awake link costs about 1.5 µs per step, so the legs are one link each and the
bodies may sleep (see :func:`build_humanoid`).

The base frame is the ground point under the torso, +x forward, so posing a standing robot is
``(x, y, 0)`` with its yaw.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from sim_bridge.constants import (
    CAMERA_HEIGHT_M,
    FALLEN_HEIGHT_M,
    KICK_CONTACT_S,
    KICK_DURATION_S,
    ROBOT_CAPSULE_TOP_M,
    ROBOT_MASS_KG,
    ROBOT_RADIUS_M,
    ROBOT_RESTITUTION,
)

TEAM_RGBA = {"blue": (0.15, 0.3, 0.9, 1.0), "red": (0.9, 0.15, 0.15, 1.0)}
_LIMB_RGBA = (0.85, 0.85, 0.85, 1.0)


class Link(NamedTuple):
    """One visual link: its joint (on the parent, axis in the parent frame) and its box."""

    name: str
    parent: str  # "torso" is the base
    joint_xyz: tuple[float, float, float]
    axis: tuple[float, float, float]
    box_half: tuple[float, float, float]
    box_xyz: tuple[float, float, float]  # box centre from the joint
    mass_kg: float


_TORSO_MASS_KG = 2.2
# Ground-up layout of a 0.52 m robot; masses sum to ROBOT_MASS_KG.
LINKS: tuple[Link, ...] = (
    Link("head_pan", "torso", (0.0, 0.0, ROBOT_CAPSULE_TOP_M), (0, 0, 1), (0.02, 0.02, 0.02), (0, 0, 0.02), 0.1),
    Link("head_tilt", "head_pan", (0.0, 0.0, CAMERA_HEIGHT_M - ROBOT_CAPSULE_TOP_M), (0, 1, 0),
         (0.05, 0.06, 0.05), (0.0, 0.0, 0.0), 0.3),
    Link("left_shoulder", "torso", (0.0, 0.15, 0.36), (0, 1, 0), (0.025, 0.025, 0.1), (0, 0.01, -0.1), 0.15),
    Link("right_shoulder", "torso", (0.0, -0.15, 0.36), (0, 1, 0), (0.025, 0.025, 0.1), (0, -0.01, -0.1), 0.15),
    Link("left_hip", "torso", (0.0, 0.055, 0.22), (0, 1, 0), (0.035, 0.035, 0.11), (0.0, 0.0, -0.11), 0.55),
    Link("right_hip", "torso", (0.0, -0.055, 0.22), (0, 1, 0), (0.035, 0.035, 0.11), (0.0, 0.0, -0.11), 0.55),
)
JOINT = {link.name: index for index, link in enumerate(LINKS)}
assert abs(_TORSO_MASS_KG + sum(link.mass_kg for link in LINKS) - ROBOT_MASS_KG) < 1e-9


def build_humanoid(client, team: str, limbs: bool) -> int:
    """Create one humanoid in ``client`` (a ``BulletClient``) and return its body id; without
    ``limbs``, the torso alone (the camera needs no head: its pose is computed, no image drawn).

    The base is kinematic (mass 0): the walk model moves it by setting its pose. Long because
    PyBullet's multi-body call takes every link's eleven properties at once.
    """
    import pybullet

    capsule_height = ROBOT_CAPSULE_TOP_M - 2 * ROBOT_RADIUS_M
    torso_centre = (0.0, 0.0, ROBOT_CAPSULE_TOP_M / 2)
    collision = client.createCollisionShape(
        pybullet.GEOM_CAPSULE, radius=ROBOT_RADIUS_M, height=capsule_height,
        collisionFramePosition=torso_centre,
    )
    visual = client.createVisualShape(
        pybullet.GEOM_CAPSULE, radius=ROBOT_RADIUS_M * 0.8, length=capsule_height,
        visualFramePosition=torso_centre, rgbaColor=TEAM_RGBA.get(team, _LIMB_RGBA),
    )
    links = LINKS if limbs else ()
    link_visuals = [
        client.createVisualShape(pybullet.GEOM_BOX, halfExtents=link.box_half,
                                 visualFramePosition=link.box_xyz, rgbaColor=_LIMB_RGBA)
        for link in links
    ]
    count = len(links)
    body = client.createMultiBody(
        baseMass=0.0,
        baseCollisionShapeIndex=collision,
        baseVisualShapeIndex=visual,
        linkMasses=[link.mass_kg for link in links],
        linkCollisionShapeIndices=[-1] * count,
        linkVisualShapeIndices=link_visuals,
        linkPositions=[link.joint_xyz for link in links],
        linkOrientations=[(0, 0, 0, 1)] * count,
        linkInertialFramePositions=[(0, 0, 0)] * count,
        linkInertialFrameOrientations=[(0, 0, 0, 1)] * count,
        linkParentIndices=[0 if link.parent == "torso" else JOINT[link.parent] + 1 for link in links],
        linkJointTypes=[pybullet.JOINT_REVOLUTE] * count,
        linkJointAxis=[link.axis for link in links],
    )
    client.setJointMotorControlArray(body, list(range(count)), pybullet.VELOCITY_CONTROL,
                                     forces=[0.0] * count)
    # Nothing but the walk model moves the body: letting the solver put it to sleep halves the
    # cost of a physics step (measured, 4 robots); the ball still collides with it.
    for link in range(-1, count):
        client.changeDynamics(body, link, activationState=pybullet.ACTIVATION_STATE_ENABLE_SLEEPING)
    client.changeDynamics(body, -1, restitution=ROBOT_RESTITUTION, lateralFriction=0.5)
    return body


def base_pose(x_m: float, y_m: float, theta_rad: float, fallen: bool):
    """Position and quaternion of the base: upright, or lying face down along the heading."""
    half = theta_rad / 2
    if not fallen:
        return (x_m, y_m, 0.0), (0.0, 0.0, math.sin(half), math.cos(half))
    # yaw then a quarter turn forward about the robot's y axis
    s, c = math.sin(math.pi / 4), math.cos(math.pi / 4)
    sy, cy = math.sin(half), math.cos(half)
    quaternion = (-sy * s, cy * s, sy * c, cy * c)
    return (x_m, y_m, FALLEN_HEIGHT_M), quaternion


def joint_angles(pan_rad: float, tilt_rad: float, kick_elapsed_s: float | None, kick_left: bool) -> list[float]:
    """Joint angles in ``LINKS`` order: head as commanded, arms hanging, the kicking leg in swing.

    The swing pulls the leg back until ``KICK_CONTACT_S``, then forward through the ball.
    """
    angles = [0.0] * len(LINKS)
    angles[JOINT["head_pan"]] = pan_rad
    angles[JOINT["head_tilt"]] = tilt_rad
    if kick_elapsed_s is not None:
        if kick_elapsed_s < KICK_CONTACT_S:
            hip = 0.5 * kick_elapsed_s / KICK_CONTACT_S
        else:
            hip = 0.5 - 1.3 * min(1.0, (kick_elapsed_s - KICK_CONTACT_S) / (KICK_DURATION_S - KICK_CONTACT_S))
        # positive pitch about +y swings the foot backwards
        angles[JOINT["left_hip" if kick_left else "right_hip"]] = hip
    return angles
