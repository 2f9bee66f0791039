"""Properties of the walk model: any command, however wild, yields a gait within its limits."""

from __future__ import annotations

import math

from hypothesis import given
from hypothesis import strategies as st

from sim_bridge import gait
from sim_bridge.constants import (
    CONTROL_DT_S,
    WALK_ACCEL_MPS2,
    WALK_ALPHA_RPS2,
    WALK_OMEGA_MAX_RPS,
    WALK_VX_BACK_MPS,
    WALK_VX_MAX_MPS,
    WALK_VY_MAX_MPS,
)

anything = st.floats(allow_nan=True, allow_infinity=True)
commands = st.lists(st.tuples(anything, anything, anything), min_size=1, max_size=30)


@given(commands)
def test_the_gait_stays_within_its_speed_and_acceleration_limits(sequence):
    velocity = gait.STOP
    for command in sequence:
        target = gait.clip_command(*command)
        following = gait.ramp(velocity, target, CONTROL_DT_S)
        assert -WALK_VX_BACK_MPS <= following.vx_mps <= WALK_VX_MAX_MPS
        assert abs(following.vy_mps) <= WALK_VY_MAX_MPS
        assert abs(following.omega_rps) <= WALK_OMEGA_MAX_RPS
        eps = 1e-12
        assert abs(following.vx_mps - velocity.vx_mps) <= WALK_ACCEL_MPS2 * CONTROL_DT_S + eps
        assert abs(following.vy_mps - velocity.vy_mps) <= WALK_ACCEL_MPS2 * CONTROL_DT_S + eps
        assert abs(following.omega_rps - velocity.omega_rps) <= WALK_ALPHA_RPS2 * CONTROL_DT_S + eps
        velocity = following


@given(st.floats(-0.2, 0.2), st.floats(-0.12, 0.12), st.floats(-1.0, 1.0), st.floats(-math.pi, math.pi))
def test_advancing_a_pose_moves_by_speed_times_time(vx, vy, omega, theta):
    x, y, new_theta = gait.advance_pose(1.0, -1.0, theta, gait.Velocity(vx, vy, omega), CONTROL_DT_S)
    assert math.isclose(math.hypot(x - 1.0, y + 1.0), math.hypot(vx, vy) * CONTROL_DT_S, rel_tol=1e-9, abs_tol=1e-12)
    assert math.isclose(new_theta - theta, omega * CONTROL_DT_S, abs_tol=1e-12)
