"""Tiny roles for the runtime's tests: ``python -m cross_roles --team blue --robot 1
--params-json '{"role": "echo"}'`` (with tests/cross on PYTHONPATH); ``role`` picks one."""

from __future__ import annotations

import numpy as np

from cross import keys
from cross.messages import Odometry, Pose, TeamState
from cross.node import Every, Input, OnTick, Output, RoleContext, main


class Echo:
    """Answers every Pose on ``params["in"]`` (default ``cross/<team>/<robot>/echo/ping``) with the
    same Pose on ``cross/<team>/<robot>/echo/pong``."""

    name = "echo"

    def __init__(self, ctx: RoleContext):
        source = ctx.params.get("in", keys.data_key(ctx.team, ctx.robot, "echo", "ping"))
        self.inputs = {"ping": Input(source, Pose, kind=ctx.params.get("kind", "latest"))}
        self.outputs = {"pong": Output(keys.data_key(ctx.team, ctx.robot, "echo", "pong"), Pose)}
        self.trigger = OnTick("ping")

    def step(self, tick, inputs):
        ping = inputs["ping"]
        ping = ping[0] if isinstance(ping, list) else ping
        return {"pong": Pose(tick=ping.tick, x_m=ping.x_m, y_m=ping.y_m, theta_rad=ping.theta_rad)}


class Ticker:
    """Publishes an Odometry at ``params["hz"]`` whose x counts the steps."""

    name = "ticker"

    def __init__(self, ctx: RoleContext):
        self.inputs = {}
        self.outputs = {"odometry": Output(keys.data_key(ctx.team, ctx.robot, "ticker", "odometry"), Odometry)}
        self.trigger = Every(float(ctx.params.get("hz", 20.0)))
        self.count = 0

    def step(self, tick, inputs):
        self.count += 1
        return {"odometry": Odometry(x_m=float(self.count), y_m=0.0, theta_rad=0.0)}


class Teammates:
    """Lockstep: on each odometry tick t, sums the x of every teammate's TeamState of tick t - 1."""

    name = "teammates"

    def __init__(self, ctx: RoleContext):
        mates = tuple(keys.data_key(ctx.team, r, "mate", "team") for r in ctx.params["mates"])
        self.inputs = {
            "beat": Input(keys.sim_key(ctx.team, ctx.robot, "odometry"), Odometry),
            "team": Input(f"cross/{ctx.team}/*/mate/team", TeamState, kind="sync", publishers=mates,
                          lag=1, deadline_s=float(ctx.params.get("deadline_s", 1.0))),
        }
        self.outputs = {"sum": Output(keys.data_key(ctx.team, ctx.robot, "teammates", "sum"), Pose)}
        self.trigger = OnTick("beat")

    def step(self, tick, inputs):
        team = inputs["team"]
        return {"sum": Pose(x_m=sum(m.x_m for m in team.values()), y_m=float(len(team)), theta_rad=0.0)}


class Chain:
    """A lockstep stage with state and seeded noise: on odometry tick t it publishes
    ``x = odometry.x + 0.5 * (sum of the other robots' x of tick t - 1) + noise``."""

    name = "chain"

    def __init__(self, ctx: RoleContext):
        mates = tuple(keys.data_key(ctx.team, r, "chain", "out") for r in ctx.params["robots"] if r != ctx.robot)
        self.inputs = {
            "beat": Input(keys.sim_key(ctx.team, ctx.robot, "odometry"), Odometry),
            "mates": Input(f"cross/{ctx.team}/*/chain/out", Pose, kind="sync", publishers=mates, lag=1, deadline_s=5.0),
        }
        self.outputs = {"out": Output(keys.data_key(ctx.team, ctx.robot, "chain", "out"), Pose)}
        self.trigger = OnTick("beat")
        self.rng = np.random.default_rng([ctx.params["seed"], ctx.robot])

    def step(self, tick, inputs):
        mates = inputs["mates"]
        x = inputs["beat"].x_m + 0.5 * sum(m.x_m for m in mates.values()) + self.rng.normal()
        return {"out": Pose(x_m=x, y_m=float(len(mates)), theta_rad=0.0)}


ROLES = {"echo": Echo, "ticker": Ticker, "teammates": Teammates, "chain": Chain}


def make_role(ctx: RoleContext):
    return ROLES[ctx.params.get("role", "echo")](ctx)


if __name__ == "__main__":
    raise SystemExit(main(make_role))
