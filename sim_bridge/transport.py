"""The simulator's side of the bus: it publishes the sensors and takes the commands and heads.

Each tick it publishes, for every present robot, ``cross/sim/<team>/<robot>/{camera,imu,odometry}``,
then ``cross/sim/truth``, ``cross/sim/referee`` (only when it says something new: the sensors
``imu`` and ``odometry`` name the tick of the referee in force) and last ``cross/sim/clock`` (the
beat); it takes ``cross/<team>/<robot>/control/command`` and ``cross/<team>/<robot>/vision/head``
into the :class:`~sim_bridge.commands.Commands`. Every ``HEARTBEAT_PERIOD_S`` it publishes a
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
REFEREE_AGAIN_S = 0.5
"""In lockstep the referee in force is published again at the first tick after a role declares
its liveliness token (it listens: it started late, was restarted, or came back from a partition,
and missed the referee in force, for which its steps wait, each up to its sync deadline), and
after this much wall time without one, whatever else was missed. At 30 times real time that is
one referee in some 300 ticks."""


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
        self._referee_sent: Referee | None = None  # the newest referee published, and what it said
        self._referee_said: tuple | None = None
        self._referee_due, self._referee_again_at = False, 0.0
        self._joined = bus.joined()  # a role that joined late missed the referee in force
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
        referee = self._referee_of(obs)
        for robot, (camera, imu, odometry) in self._sensors.items():
            if robot not in obs.cameras:
                continue
            obs.imus[robot].referee_tick = obs.odometries[robot].referee_tick = referee.tick
            for publisher, message in ((camera, obs.cameras[robot]), (imu, obs.imus[robot]),
                                       (odometry, obs.odometries[robot])):
                if message.stamp_ns == 0:
                    message.stamp_ns = stamp
                publisher.put(message)
        if obs.truth.stamp_ns == 0:
            obs.truth.stamp_ns = stamp
        self._truth.put(obs.truth)
        if self._referee_due or obs.tick == self._tick or time.monotonic() >= self._referee_again_at \
                or self._joined():
            if referee.stamp_ns == 0:
                referee.stamp_ns = stamp
            self._put_referee(referee)
        self._clock.put(Clock(tick=obs.tick, stamp_ns=stamp, sim_time_s=obs.sim_time_s, dt_s=CONTROL_DT_S,
                              trial=trial, mode=self.mode))
        self._tick = obs.tick
        self._ticks += 1
        self.beat()

    def _referee_of(self, obs: Observation) -> Referee:
        """The referee in force at ``obs``'s tick, which the sensors name: in lockstep its own when
        it says something new (another trial, state or outcome), else the last one published
        (every role but communication reads the referee: one every tick was a fifth of a
        multi-process launch's messages); in realtime its own, every tick (a lossy link may drop
        any one of them)."""
        said = _said(obs.referee)
        if said != self._referee_said or self.mode == "realtime":
            self._referee_sent, self._referee_said, self._referee_due = obs.referee, said, True
        return self._referee_sent

    def publish_referee(self, referee: Referee) -> None:
        referee.stamp_ns = time.time_ns()
        self._referee_sent, self._referee_said = referee, _said(referee)
        self._put_referee(referee)
        self._view.offer()

    def _put_referee(self, referee: Referee) -> None:
        self._referee.put(referee)
        self._referee_due, self._referee_again_at = False, time.monotonic() + REFEREE_AGAIN_S

    def receive_until(self, wake_at: float) -> None:
        """Take in what arrives until the monotonic time ``wake_at`` (at most ``_WAKE_S`` from
        now) or until something does: one turn of the process's loop."""
        self.beat()
        if self._joined() and self._referee_sent is not None:  # while a tick waits for a restarted role
            self._put_referee(self._referee_sent)
        self.loop.turn(min(wake_at, time.monotonic() + _WAKE_S))

    def wake(self) -> None:
        """End the wait for commands now (reentrant: a signal handler may call it)."""
        self.loop.wake()


def _said(referee: Referee) -> tuple:
    """What a referee says, without when it says it (its tick and stamp)."""
    return tuple(getattr(referee, name) for name in referee.__struct_fields__ if name not in ("tick", "stamp_ns"))
