"""The referee in force: the simulator publishes the referee when it says something new (and
again after a while without one), its sensors name the tick of the one in force, and a role's
step of tick t reads that one, waiting for it as for any synchronised input. The shell on the
in-process bus, the bridge with a real PyBullet trial."""

from __future__ import annotations

import time

import msgspec
import pytest

from cross import keys
from cross.bus import Bus
from cross.codec import Decoder
from cross.messages import Imu, Odometry, Pose, Referee
from cross.node import NodeLoop
from cross.node_inputs import FUTURE_TICKS
from cross.role import Input, OnTick, Output, Role, RoleContext, same_tick
from sim_bridge import transport
from sim_bridge.scenario import load_scenario
from sim_bridge.transport import Bridge
from sim_bridge.trial import Trial

PING = keys.data_key("blue", 1, "echo", "ping")
PONG = keys.data_key("blue", 1, "echo", "pong")
ODOMETRY = keys.sim_key("blue", 1, "odometry")


class _Inputs(msgspec.Struct):
    tick: int
    ping: Pose
    odometry: Odometry | None = None
    referee: Referee | None = None


class _Outputs(msgspec.Struct):
    pong: Pose


def _feed():
    """A role that reads its ping (the trigger), its odometry and the referee, on a bus without a
    session; what each step saw, the resets, and the publishers that feed it."""
    seen: list[tuple[int, Referee | None]] = []
    resets: list[int] = []

    def step(inputs: _Inputs) -> _Outputs:
        seen.append((inputs.tick, inputs.referee))
        return _Outputs(Pose(x_m=0.0, y_m=0.0, theta_rad=0.0))

    role = Role(name="echo", step=step, reads=_Inputs, trigger=OnTick("ping"),
                reset=lambda referee: resets.append(referee.trial),
                inputs={"ping": Input(PING, Pose), "odometry": same_tick(ODOMETRY, Odometry),
                        "referee": same_tick(keys.SIM_REFEREE, Referee)},
                outputs={"pong": Output(PONG, Pose)})
    bus = Bus(None)
    loop = NodeLoop(bus, [(RoleContext(team="blue", robot=1), role)])
    publishers = {name: bus.publisher(key, kind) for name, key, kind in (
        ("ping", PING, Pose), ("odometry", ODOMETRY, Odometry), ("referee", keys.SIM_REFEREE, Referee))}

    def put(name: str, message) -> None:
        publishers[name].put(message)
        for _ in range(3):
            loop.turn(time.monotonic())

    return put, seen, resets, loop


def _tick(put, t: int, named: int) -> None:
    put("odometry", Odometry(tick=t, x_m=0.0, y_m=0.0, theta_rad=0.0, referee_tick=named))
    put("ping", Pose(tick=t, x_m=0.0, y_m=0.0, theta_rad=0.0))


def test_a_step_reads_the_referee_its_sensor_names_and_waits_for_a_new_one() -> None:
    put, seen, resets, loop = _feed()
    first = Referee(tick=0, state="playing", seed=1, trial=0)
    put("referee", first)
    for t in range(20):  # past FUTURE_TICKS: the clock goes on with the sensors, not the referee
        _tick(put, t, 0)
    assert [t for t, _ in seen] == list(range(20)) and all(referee is first for _, referee in seen)
    assert loop.nodes[0].sync_timeouts == 0 and loop.nodes[0].refused == 0

    _tick(put, 20, 20)  # the referee changed at 20: the step waits for it
    assert len(seen) == 20  # the positive control follows: it steps once the referee is in
    new = Referee(tick=20, state="playing", seed=1, trial=1)
    put("referee", new)
    assert seen[-1] == (20, new) and resets == [0, 1]


def test_a_sensor_naming_no_referee_leaves_the_referee_of_its_own_tick() -> None:
    put, seen, _, _ = _feed()
    for t in range(3):
        put("referee", Referee(tick=t, state="playing", seed=1, trial=0))
        _tick(put, t, -1)
    assert [(t, referee.tick) for t, referee in seen] == [(0, 0), (1, 1), (2, 2)]
    _tick(put, 3, -1)  # no referee of tick 3 yet: it waits, as for any synchronised input
    assert len(seen) == 3
    put("referee", Referee(tick=3, state="playing", seed=1, trial=0))
    assert seen[-1][0] == 3 and seen[-1][1].tick == 3


def test_a_sensor_cannot_name_a_referee_newer_than_its_tick() -> None:
    put, seen, _, _ = _feed()
    put("referee", Referee(tick=0, state="playing", seed=1, trial=0))
    _tick(put, 0, 0)
    _tick(put, 1, 9)  # forged: read as tick 1's own referee, which is not in
    assert len(seen) == 1
    put("referee", Referee(tick=1, state="playing", seed=1, trial=0))
    assert seen[-1][0] == 1 and seen[-1][1].tick == 1


def test_the_clock_follows_the_sensors_and_still_bounds_a_forged_future_tick() -> None:
    put, seen, _, loop = _feed()
    put("referee", Referee(tick=0, state="playing", seed=1, trial=0))
    for t in range(30):
        _tick(put, t, 0)
    assert len(seen) == 30
    put("ping", Pose(tick=29 + FUTURE_TICKS, x_m=0.0, y_m=0.0, theta_rad=0.0))  # positive control: admitted
    put("ping", Pose(tick=30 + FUTURE_TICKS, x_m=0.0, y_m=0.0, theta_rad=0.0))  # past the margin
    assert loop.nodes[0].refused == 1


def _bridge(mode: str):
    """A bridge on a bus without a session and what it publishes: the referees and each tick's
    odometry and IMU of blue/1, in order."""
    bus = Bus(None)
    bridge = Bridge(NodeLoop(bus, []), ["blue/1", "blue/2", "red/1", "red/2"], mode)
    heard: list = []
    for key, kind in ((keys.SIM_REFEREE, Referee), (ODOMETRY, Odometry), (keys.sim_key("blue", 1, "imu"), Imu)):
        bus.subscribe(key, kind, lambda key, message, now: heard.append(message), Decoder())
    return bridge, bus, heard


def _play(bridge: Bridge, bus: Bus, trial: Trial, ticks: int) -> None:
    obs = trial.reset()
    for _ in range(ticks):
        bridge.publish(obs, trial.trial)
        bus.wait(time.monotonic())
        obs = trial.step({}, {})


def test_the_bridge_publishes_the_referee_when_it_says_something_new_and_names_it_in_the_sensors() -> None:
    bridge, bus, heard = _bridge("lockstep")
    with Trial(load_scenario("midfield"), seed=1, trial=0) as trial:
        _play(bridge, bus, trial, 10)
        referees = [m for m in heard if isinstance(m, Referee)]
        assert [(r.tick, r.state) for r in referees] == [(0, "initial"), (1, "playing")]  # two in ten ticks
        sensors = [m for m in heard if not isinstance(m, Referee)]
        assert [m.referee_tick for m in sensors] == [0, 0] + [1] * 18

        obs = trial.step({}, {})
        finished = msgspec.structs.replace(obs.referee, state="finished", outcome="timeout")
        obs = obs._replace(referee=finished)
        bridge.publish(obs, trial.trial)  # says something new: out at once, named by the sensors
        bus.wait(time.monotonic())
        assert heard[-1] is finished and heard[-2].referee_tick == heard[-3].referee_tick == obs.tick

        bridge.publish(obs, trial.trial)  # the same tick again (start-up repeats its first)
        bus.wait(time.monotonic())
        assert heard[-1] is finished


def test_the_referee_in_force_goes_out_again_after_a_while_and_every_tick_in_realtime(monkeypatch) -> None:
    monkeypatch.setattr(transport, "REFEREE_AGAIN_S", 0.0)  # a late joiner's wait, made nil
    bridge, bus, heard = _bridge("lockstep")
    with Trial(load_scenario("midfield"), seed=1, trial=0) as trial:
        _play(bridge, bus, trial, 3)
    referees = [m for m in heard if isinstance(m, Referee)]
    assert [r.tick for r in referees] == [0, 1, 1]  # the one in force goes out again, with its own tick

    monkeypatch.setattr(transport, "REFEREE_AGAIN_S", 3600.0)
    bridge, bus, heard = _bridge("realtime")
    with Trial(load_scenario("midfield"), seed=1, trial=0) as trial:
        _play(bridge, bus, trial, 3)
    assert [m.tick for m in heard if isinstance(m, Referee)] == [0, 1, 2]
    assert [m.referee_tick for m in heard if isinstance(m, Odometry)] == [0, 1, 2]


@pytest.mark.parametrize("name", ["tick", "stamp_ns"])
def test_what_a_referee_says_leaves_out_only_when_it_says_it(name: str) -> None:
    referee = Referee(tick=3, stamp_ns=5, state="playing", seed=1, trial=2)
    assert transport._said(msgspec.structs.replace(referee, **{name: 99})) == transport._said(referee)
    assert transport._said(msgspec.structs.replace(referee, trial=3)) != transport._said(referee)


def test_the_bus_tells_when_a_role_of_another_session_declares_its_token(hub) -> None:
    from cross.config import SessionConfig
    from cross.session import open_session
    from cross_harness import wait_for

    endpoint, session = hub
    with open_session(SessionConfig(mode="peer", listen=[], connect=[endpoint])) as own:
        joined = Bus(own).joined()
        time.sleep(0.2)
        assert not joined()  # nobody declared anything yet
        session.liveliness().declare_token(keys.SIM_LIVELINESS)  # not a role's token
        time.sleep(0.2)
        assert not joined()
        token = session.liveliness().declare_token(keys.liveliness_key("blue", 2, "decision"))
        assert wait_for(joined, 5), "the role's token never showed"  # the positive control
        assert not joined()  # told once
        token.undeclare()
        time.sleep(0.2)
        assert not joined()  # a token withdrawn is no join
    assert not Bus(None).joined()()
