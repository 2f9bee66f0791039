"""The simulator's side of the bus: it publishes the sensors and takes the commands and heads.

Each tick it publishes, for every present robot, ``cross/sim/<team>/<robot>/{camera,imu,odometry}``,
then ``cross/sim/truth``, ``cross/sim/referee`` and last ``cross/sim/clock`` (the beat); it takes
``cross/<team>/<robot>/control/command`` and ``cross/<team>/<robot>/vision/head`` into the
:class:`~sim_bridge.commands.Commands`. Every ``HEARTBEAT_PERIOD_S`` it publishes a
:class:`~cross.messages.Heartbeat` on ``cross/sim/bridge/heartbeat`` counting the payloads it
refused, which the manager shows in status, and, only while a viewer subscribes, the view stream
``cross/sim/view`` (:mod:`cross.view.stream`: a snapshot of the match at most 20 times a second,
in place of every message for the viewer). Roles hosted in this process (a single-process
launch) are on the same bus, so they and the simulator hand each other the messages themselves.
"""

from __future__ import annotations

import os
import time
from typing import Literal

from cross import keys
from cross.bus import Bus, decoder_for
from cross.messages import Camera, Clock, Command, Head, Heartbeat, Imu, Message, Odometry, Referee, Truth
from cross.node import HEARTBEAT_PERIOD_S, NodeLoop
from cross.view.stream import ViewStream
from sim_bridge.commands import Commands
from sim_bridge.constants import CONTROL_DT_S
from sim_bridge.trial import Observation

_WAKE_S = 0.1  # the longest a wait goes without looking at the stop request


class Bridge:
    """Publishers of the sensors, subscribers of the commands and heads, on ``loop``'s bus; its
    waits turn ``loop``, which steps the hosted roles, if any."""

    def __init__(self, loop: NodeLoop, robots: list[str], mode: Literal["lockstep", "realtime"]) -> None:
        bus: Bus = loop.bus
        self.loop, self.mode = loop, mode
        self.commands = Commands(robots)
        self._decoder = decoder_for("bridge")
        self._sensors = {}
        for robot in robots:
            team, number = robot.split("/")
            self._sensors[robot] = tuple(bus.publisher(keys.sim_key(team, number, name), cls)
                                         for name, cls in (("camera", Camera), ("imu", Imu), ("odometry", Odometry)))
            bus.subscribe(keys.data_key(team, number, "control", "command"), Command,
                          self._taker(robot, self.commands.put_command), self._decoder)
            bus.subscribe(keys.data_key(team, number, "vision", "head"), Head,
                          self._taker(robot, self.commands.put_head), self._decoder)
        # The truth is for viewers and may be dropped; the lockstep beat may not.
        self._truth = bus.publisher(keys.SIM_TRUTH, Truth, lossless=False)
        self._referee = bus.publisher(keys.SIM_REFEREE, Referee)
        self._clock = bus.publisher(keys.SIM_CLOCK, Clock)
        self._token = None if bus.session is None else bus.session.liveliness().declare_token(keys.SIM_LIVELINESS)
        self._heartbeat = bus.publisher(keys.SIM_HEARTBEAT, Heartbeat, lossless=False, express=False)
        self._view = ViewStream(bus)
        self._beat_at = 0.0
        self._tick = -1
        self._inputs = self._ticks = 0

    @property
    def hosts_roles(self) -> bool:
        """Whether the robots' roles run in this process (a single-process launch hosts all of
        them, any other none)."""
        return bool(self.loop.nodes)

    @property
    def decoder(self):
        """The decoder of everything the bridge takes in (its errors are the heartbeat's)."""
        return self._decoder

    def _taker(self, robot: str, put):
        def take(key: str, message: Message, now: float) -> None:
            self._inputs += 1
            put(robot, message)

        return take

    def beat(self) -> None:
        """Publish the bridge's heartbeat if one is due (every HEARTBEAT_PERIOD_S of wall time),
        and the view stream's snapshot if one is due (at most 20 a second, only while watched)."""
        now = time.monotonic()
        self._view.offer(now)
        if now < self._beat_at:
            return
        self._beat_at = now + HEARTBEAT_PERIOD_S
        self._heartbeat.put(Heartbeat(
            tick=self._tick, stamp_ns=time.time_ns(), role="bridge", pid=os.getpid(), inputs=self._inputs,
            outputs=self._ticks, decode_errors=self._decoder.total_errors + self.commands.refused,
            steps=self._ticks))

    def publish(self, obs: Observation, trial: int) -> None:
        """Every message of one tick; the clock goes last, as the beat that the tick is complete.
        A tick published again (start-up) is published as it was: its messages are values."""
        stamp = time.time_ns()
        self.commands.tick = max(self.commands.tick, obs.tick)
        for robot, (camera, imu, odometry) in self._sensors.items():
            if robot not in obs.cameras:
                continue
            for publisher, message in ((camera, obs.cameras[robot]), (imu, obs.imus[robot]),
                                       (odometry, obs.odometries[robot])):
                if message.stamp_ns == 0:
                    message.stamp_ns = stamp
                publisher.put(message)
        for message in (obs.truth, obs.referee):
            if message.stamp_ns == 0:
                message.stamp_ns = stamp
        self._truth.put(obs.truth)
        self._referee.put(obs.referee)
        self._clock.put(Clock(tick=obs.tick, stamp_ns=stamp, sim_time_s=obs.sim_time_s, dt_s=CONTROL_DT_S,
                              trial=trial, mode=self.mode))
        self._tick = obs.tick
        self._ticks += 1
        self.beat()

    def publish_referee(self, referee: Referee) -> None:
        referee.stamp_ns = time.time_ns()
        self._referee.put(referee)
        self._view.offer()

    def receive_until(self, wake_at: float) -> None:
        """Take in what arrives until the monotonic time ``wake_at`` (at most ``_WAKE_S`` from
        now) or until something does: one turn of the process's loop."""
        self.beat()
        self.loop.turn(min(wake_at, time.monotonic() + _WAKE_S))

    def wake(self) -> None:
        """End the wait for commands now (reentrant: a signal handler may call it)."""
        self.loop.wake()
