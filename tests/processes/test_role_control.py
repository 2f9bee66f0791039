"""The control step alone: gait limits, kick sequence, stand-up."""

from __future__ import annotations

import math

from hypothesis import given, settings, strategies as st

from cross.messages import Command, Imu, Motion
from processes.control import Control, ControlParams

LIM = ControlParams().limits
DT = ControlParams().period_s
EPS = 1e-9

motions = st.builds(
    Motion,
    vx_mps=st.floats(-2, 2), vy_mps=st.floats(-2, 2), omega_rps=st.floats(-10, 10),
    kick_speed_mps=st.one_of(st.just(0.0), st.floats(0.1, 10)),
    kick_direction_rad=st.floats(-math.pi, math.pi),
)
inputs = st.lists(st.tuples(motions, st.booleans(), st.sampled_from([1, 1, 1, 2])), max_size=60)


@settings(max_examples=150, deadline=None)
@given(inputs)
def test_commands_never_exceed_the_gait_limits(sequence) -> None:
    control = Control()
    tick, previous = 0, Command()  # it starts standing
    for motion, fallen, gap in sequence:
        tick += gap
        cmd = control.step(motion, Imu(yaw_rad=0.0, gyro_z_rps=0.0, fallen=fallen), tick)
        assert -LIM.backward_mps - EPS <= cmd.vx_mps <= LIM.forward_mps + EPS
        assert abs(cmd.vy_mps) <= LIM.side_mps + EPS
        assert abs(cmd.omega_rps) <= LIM.turn_rps + EPS
        assert 0.0 <= cmd.kick_speed_mps <= LIM.kick_speed_mps
        assert abs(cmd.kick_direction_rad) <= LIM.kick_cone_rad + EPS
        if cmd.stand_up or cmd.kick_speed_mps > 0:
            assert cmd.vx_mps == cmd.vy_mps == cmd.omega_rps == 0.0
        if cmd.kick_speed_mps > 0:
            assert not previous.stand_up
            assert previous.vx_mps == previous.vy_mps == previous.omega_rps == 0.0  # stopped first
        if not cmd.stand_up:
            dt = gap * DT
            assert abs(cmd.vx_mps - previous.vx_mps) <= LIM.forward_accel_mps2 * dt + EPS
            assert abs(cmd.vy_mps - previous.vy_mps) <= LIM.side_accel_mps2 * dt + EPS
            assert abs(cmd.omega_rps - previous.omega_rps) <= LIM.turn_accel_rps2 * dt + EPS
        previous = cmd


def test_a_kick_stops_the_robot_kicks_once_and_recovers() -> None:
    control = Control()
    for tick in range(20):
        cmd = control.step(Motion(vx_mps=0.2), None, tick)
    assert cmd.vx_mps == 0.2
    kicks, stopped_before = [], None
    for tick in range(20, 60):
        cmd = control.step(Motion(vx_mps=0.2, kick_speed_mps=3.0, kick_direction_rad=1.0), None, tick)
        if cmd.kick_speed_mps > 0:
            kicks.append(tick)
            stopped_before = previous.vx_mps
        previous = cmd
    # ramping down from 0.2 m/s at 0.4 m/s^2 takes 0.5 s = 10 ticks, then the kick, then recovery
    assert kicks[0] == 30
    assert stopped_before == 0.0
    recover_ticks = round(ControlParams().kick_recover_s / DT)
    assert [b - a for a, b in zip(kicks, kicks[1:])] == [recover_ticks + 1] * (len(kicks) - 1)
    assert len(kicks) == 3


def test_kick_direction_is_limited_to_the_kicking_cone() -> None:
    control = Control()
    cmd = control.step(Motion(kick_speed_mps=2.0, kick_direction_rad=1.2), None, 0)
    assert (cmd.kick_speed_mps, cmd.kick_direction_rad) == (2.0, LIM.kick_cone_rad)


def test_a_fall_asks_to_stand_up_until_up_then_settles_before_walking() -> None:
    control = Control()
    for tick in range(10):
        control.step(Motion(vx_mps=0.2), None, tick)
    down = Imu(yaw_rad=0.0, gyro_z_rps=0.0, fallen=True)
    up = Imu(yaw_rad=0.0, gyro_z_rps=0.0, fallen=False)
    assert all(control.step(Motion(vx_mps=0.2), down, t).stand_up for t in range(10, 30))
    settle = round(ControlParams().stand_up_settle_s / DT)
    after = [control.step(Motion(vx_mps=0.2), up, t) for t in range(30, 30 + settle + 3)]
    assert not any(c.stand_up for c in after)
    assert all(c.vx_mps == 0.0 for c in after[:settle])
    assert after[settle].vx_mps > 0.0
