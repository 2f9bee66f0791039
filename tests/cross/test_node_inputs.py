"""Roles of one process that wait for the same synchronised input share it: one subscription and
one history for all, each role counting and seeing every message; what one role consumes alone
(its trigger) stays its own."""

from __future__ import annotations

import time

import msgspec

from cross import keys
from cross.bus import Bus
from cross.codec import Decoder
from cross.messages import Odometry, Pose, Referee
from cross.node import NodeLoop
from cross.role import Input, OnTick, Output, Role, RoleContext, same_tick

ODOMETRY = keys.sim_key("blue", 1, "odometry")


class Reads(msgspec.Struct):
    tick: int
    ping: Pose
    odometry: Odometry | None = None


class Writes(msgspec.Struct):
    pong: Pose


def _waiting_for_odometry(name: str) -> Role:
    """Steps on its own ping, with the same tick's odometry; answers with the odometry's x."""

    def step(inputs: Reads) -> Writes:
        x = -1.0 if inputs.odometry is None else inputs.odometry.x_m
        return Writes(Pose(tick=inputs.tick, x_m=x, y_m=0.0, theta_rad=0.0))

    return Role(name=name, step=step, reads=Reads, trigger=OnTick("ping"),
                inputs={"ping": Input(keys.data_key("blue", 1, name, "ping"), Pose),
                        "odometry": same_tick(ODOMETRY, Odometry)},
                outputs={"pong": Output(keys.data_key("blue", 1, name, "pong"), Pose)})


def test_two_roles_share_one_synchronised_input_and_each_sees_and_counts_every_message() -> None:
    bus = Bus(None)
    ctx = RoleContext(team="blue", robot=1)
    loop = NodeLoop(bus, [(ctx, _waiting_for_odometry("first")), (ctx, _waiting_for_odometry("second"))])
    first, second = loop.nodes
    assert first.channels["odometry"] is second.channels["odometry"]  # one history for both
    assert first.channels["ping"] is not second.channels["ping"]  # a trigger stays its own
    pongs: dict[str, list[Pose]] = {"first": [], "second": []}
    for name, got in pongs.items():
        bus.subscribe(keys.data_key("blue", 1, name, "pong"), Pose, lambda key, msg, now, got=got: got.append(msg),
                      Decoder())
    odometry, referee = bus.publisher(ODOMETRY, Odometry), bus.publisher(keys.SIM_REFEREE, Referee)
    pings = {name: bus.publisher(keys.data_key("blue", 1, name, "ping"), Pose) for name in pongs}

    def play(tick: int, x: float) -> None:
        referee.put(Referee(tick=tick, state="playing"))  # the simulator's tick, against which old ones are old
        odometry.put(Odometry(tick=tick, x_m=x, y_m=0.0, theta_rad=0.0))
        for ping in pings.values():
            ping.put(Pose(tick=tick, x_m=0.0, y_m=0.0, theta_rad=0.0))
        for _ in range(4):
            loop.turn(time.monotonic())

    play(1, 1.5)
    play(2, 2.5)
    assert {name: [(p.tick, p.x_m) for p in got] for name, got in pongs.items()} == \
        {"first": [(1, 1.5), (2, 2.5)], "second": [(1, 1.5), (2, 2.5)]}
    assert first.inputs == second.inputs == 4  # two pings and two odometries each
    odometry.put(Odometry(tick=1, x_m=9.0, y_m=0.0, theta_rad=0.0))  # an old tick: refused for both
    loop.turn(time.monotonic())
    assert first.refused == second.refused == 1
    assert first.channels["odometry"].first(1).x_m == 1.5  # and the history kept what it had
