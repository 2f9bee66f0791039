"""The node shell: runs roles' pure steps on the process's bus and publishes their outputs.

The role contract is :mod:`cross.role`. Every role of a process gets a node here: its input
channels, its publishers on the process's :class:`~cross.bus.Bus`, its heartbeat on
``cross/<team>/<robot>/<name>/heartbeat`` and, with a session, its liveliness token
``@cross/lv/<team>/<robot>/<name>`` (declared last: a live token means the role listens). The
nodes of a process run in one thread, one step at a time, so a role never needs a lock.
"""

from __future__ import annotations

import logging
import math
import os
import statistics
import time
from collections import deque
from collections.abc import Mapping, Sequence
from typing import Any

import msgspec

from cross import keys
from cross.bus import Bus, decoder_for
from cross.channels import Fifo, LatestValue, Synchronised
from cross.config import ConfigError
from cross.messages import Heartbeat, Message, Referee
from cross.node_inputs import Freshness, SharedInputs, SimClock, reads_referee
from cross.role import Every, Input, OnTick, Role, RoleContext, same_tick
from cross.shutdown import Shutdown

HEARTBEAT_PERIOD_S = 0.25
IDLE_WAKE_S = 0.05  # how often an idle loop looks at the stop request
_STEP_TIMES_KEPT = 256
_TRIAL = "_trial"  # the referee input the shell adds to a role that resets but reads no referee
_log = logging.getLogger("cross.node")


class _Node:
    """One role inside a shell: its channels, publishers, pending steps and counters."""

    def __init__(self, bus: Bus, ctx: RoleContext, role: Role, received: set, shared: SharedInputs) -> None:
        self.ctx, self.role, self.received = ctx, role, received
        specs = inputs_of(role)
        # the input whose referee tells the shell that a new trial starts
        self._trial_input = next((name for name, spec in specs.items() if reads_referee(spec)), None)
        self._trigger_input = role.trigger.input if isinstance(role.trigger, OnTick) else None
        self.deadline_s = _deadlines(role, specs, ctx.params)
        self.decoder = decoder_for(role.name)
        self._freshness = Freshness(shared.clock)
        self.inputs = self.outputs = self.steps = self.sync_timeouts = self.refused = 0
        # A synchronised input other than the trigger is read, not consumed: shared with the
        # process's other readers of it (cross.node_inputs).
        own = {name for name, spec in specs.items() if spec.kind != "sync" or name == self._trigger_input}
        self.channels = {name: _channel(spec) if name in own else shared.channel(spec, self, self.decoder)
                         for name, spec in specs.items()}
        self._synchronised = [(name, c) for name, c in self.channels.items() if isinstance(c, Synchronised)]
        several = {name for name, spec in specs.items() if spec.kind == "sync" and spec.publishers}
        self._readers = [(name, _reader(channel, name == self._trigger_input, name in several), channel)
                         for name, channel in self.channels.items()]
        coalesce = ctx.mode == "realtime" and self._trigger_input is not None \
            and specs[self._trigger_input].kind == "latest"
        self.pending: deque[tuple[int, Message, float]] = deque(
            maxlen=1 if coalesce or self._trigger_input is None else specs[self._trigger_input].capacity)
        self.publishers = {name: bus.publisher(spec.key, spec.type) for name, spec in role.outputs.items()}
        self.heartbeat = bus.publisher(keys.heartbeat_key(ctx.team, ctx.robot, role.name), Heartbeat,
                                       lossless=False, express=False)
        self.next_due = time.monotonic()
        self.last_tick = -1
        self.step_us: deque[float] = deque(maxlen=_STEP_TIMES_KEPT)
        self.step_us_max = 0.0
        self._trial: tuple[int, int] | None = None
        self._trial_tick = -1  # the last tick stepped, to see ticks going back
        self._stepped: tuple[int, msgspec.Struct] | None = None  # the last tick stepped, its outputs
        for name, spec in specs.items():
            if name in own:
                bus.subscribe(spec.key, spec.type, self._receiver(name, spec.key), self.decoder)
        self.token = None if bus.session is None else \
            bus.session.liveliness().declare_token(keys.liveliness_key(ctx.team, ctx.robot, role.name))

    def _receiver(self, name: str, key: str):
        channel = self.channels[name]
        trigger = name == self._trigger_input
        admits, push, received = self._freshness.admits, channel.push, self.received
        heard = self._freshness.clock.hearing(key)

        def receive(key: str, msg: Message, now: float) -> None:
            tick = msg.tick
            if not admits(key, tick, now, trigger):
                self.refused += 1
                return
            if heard is not None:
                heard(msg, now)
            self.inputs += 1
            push(key, msg)
            if trigger:
                self.pending.append((tick, msg, now))
                received.add(self)
            elif self.pending:  # a step may wait for this input; without one, polling finds nothing
                received.add(self)

        return receive

    def poll(self, now: float) -> float:
        """Take every step that is due and ready; returns when this node next needs a look."""
        trigger = self.role.trigger
        if isinstance(trigger, Every):
            if now >= self.next_due:
                self._step(self._tick_of_latest(), None)
                # Skip missed beats rather than bursting to catch up.
                self.next_due = max(self.next_due + 1.0 / trigger.hz, now)
            return self.next_due
        while self.pending:
            tick, msg, since = self.pending[0]
            waiting = self._waiting_sync(tick)
            if waiting:
                deadline = since + min(self.deadline_s[name] for name in waiting)
                if now < deadline:
                    return deadline
                self.sync_timeouts += 1
                _log.warning(
                    "%s: stepping tick %d without %s after the sync deadline", self.role.name, tick,
                    ", ".join(p for name in waiting for p in self.channels[name].missing(tick)),
                )
            self.pending.popleft()
            self._step(tick, msg)
        return now + IDLE_WAKE_S

    def _waiting_sync(self, tick: int) -> list[str]:
        if tick < 0:
            return []
        return [name for name, channel in self._synchronised if not channel.ready(tick)]

    def _tick_of_latest(self) -> int:
        ticks = [c.value.tick for c in self.channels.values() if isinstance(c, LatestValue) and c.value]
        return max(ticks, default=-1)

    def _step(self, tick: int, trigger_msg: Message | None) -> None:
        """Step ``tick`` once (a tick delivered again, as the simulator re-publishes its first one
        until every robot answered, gets the outputs already computed for it: the role's state and
        random draws do not depend on how often start-up repeated it), then publish."""
        if tick >= 0 and self._stepped is not None and self._stepped[0] == tick:
            produced = self._stepped[1]
        else:
            values = self._values(tick, trigger_msg)
            if self._follow_trial(tick, values):
                values = {name: _of_trial(value, tick) for name, value in values.items()}
            start = time.perf_counter_ns()
            produced = self.role.step(self.role.reads(tick=tick, **values))
            elapsed_us = (time.perf_counter_ns() - start) / 1000.0
            self.step_us.append(elapsed_us)
            self.step_us_max = max(self.step_us_max, elapsed_us)
            self.steps += 1
            self._stepped = (tick, produced)
        if tick >= 0:
            self.last_tick = max(self.last_tick, tick)
        stamp = time.time_ns()
        for name, publisher in self.publishers.items():
            msg = getattr(produced, name)
            if msg is None:
                continue
            if msg.tick == -1:
                msg.tick = tick
            if msg.stamp_ns == 0:
                msg.stamp_ns = stamp
            publisher.put(msg)
            self.outputs += 1

    def _values(self, tick: int, trigger_msg: Message | None) -> dict[str, Any]:
        """What the step sees of each input (the trial input only if the role reads it)."""
        values: dict[str, Any] = {}
        for name, how, channel in self._readers:
            if how == _SYNC_ONE:
                values[name] = channel.first(tick)
            elif how == _LATEST:
                values[name] = channel.value
            elif how == _TRIGGER:
                values[name] = trigger_msg
            elif how == _SYNC_SEVERAL:
                values[name] = channel.arrived(tick)
            elif how == _FIFO:
                values[name] = channel.drain()
            else:  # a fifo trigger
                values[name] = [trigger_msg]
        return values

    def _follow_trial(self, tick: int, values: dict[str, Any]) -> bool:
        """Reset the role when a new trial starts: a referee of another trial than the last
        one, or ticks going back (the simulator restarted); whether it did."""
        if self.role.reset is None:
            return False
        referee = values.pop(_TRIAL) if self._trial_input == _TRIAL else values[self._trial_input]
        restarted = 0 <= tick < self._trial_tick
        self._trial_tick = tick
        trial = None if referee is None else (referee.seed, referee.trial)
        starts = restarted or (trial is not None and trial != self._trial)
        if starts:
            self.role.reset(referee)
        if trial is not None:
            self._trial = trial
        return starts

    def beat(self) -> None:
        """Publish this node's heartbeat."""
        self.heartbeat.put(Heartbeat(
            tick=self.last_tick, stamp_ns=time.time_ns(), role=self.role.name, pid=os.getpid(),
            inputs=self.inputs, outputs=self.outputs, decode_errors=self.decoder.total_errors + self.refused,
            steps=self.steps, step_us_p50=statistics.median(self.step_us) if self.step_us else 0.0,
            step_us_max=self.step_us_max, sync_timeouts=self.sync_timeouts,
        ))


# How the step reads an input (:meth:`_Node._values`)
_TRIGGER, _TRIGGER_FIFO, _SYNC_ONE, _SYNC_SEVERAL, _FIFO, _LATEST = range(6)


def _reader(channel: LatestValue | Fifo | Synchronised, trigger: bool, several: bool) -> int:
    """What the step sees of an input: the trigger's message (in a list for a fifo), a
    synchronised input's message (of its first publisher that has it) or the list of those that
    arrived (with several publishers), a fifo's drained messages, or the newest value."""
    if trigger:
        return _TRIGGER_FIFO if isinstance(channel, Fifo) else _TRIGGER
    if isinstance(channel, Synchronised):
        return _SYNC_SEVERAL if several else _SYNC_ONE
    return _FIFO if isinstance(channel, Fifo) else _LATEST


def _of_trial(value: Any, first_tick: int) -> Any:
    """What the first step of a trial (at ``first_tick``) may see of an input: nothing of the
    trial before (a teammate's last state, a stale percept), so that a seeded trial plays the
    same whether or not another trial was played before it in the same launch."""
    if isinstance(value, list):
        return [msg for msg in value if msg.tick >= first_tick]
    return None if value is not None and 0 <= value.tick < first_tick else value


def inputs_of(role: Role) -> dict[str, Input]:
    """Everything the shell subscribes to for ``role``: its inputs, and the same-tick referee a
    role that resets but reads no referee is given (the shell reads the trial from it)."""
    specs = dict(role.inputs)
    if role.reset is not None and not any(reads_referee(spec) for spec in specs.values()):
        specs[_TRIAL] = same_tick(keys.SIM_REFEREE, Referee)
    return specs


def _channel(spec: Input) -> LatestValue | Fifo | Synchronised:
    if spec.kind == "sync":
        return Synchronised(spec.publishers or (spec.key,), spec.lag)
    return Fifo(spec.capacity) if spec.kind == "fifo" else LatestValue()


def _deadlines(role: Role, specs: Mapping[str, Input], params: Mapping[str, Any]) -> dict[str, float]:
    override = params.get("sync_deadline_s")
    if override is not None and (isinstance(override, bool) or not isinstance(override, (int, float))
                                 or not 0 < override < math.inf):
        raise ConfigError(f"role {role.name}: params.sync_deadline_s: expected a positive number, got {override!r}")
    return {name: spec.deadline_s if override is None else float(override) for name, spec in specs.items()}


class NodeLoop:
    """The roles of one process on its bus, in one thread: the shell's loop, a turn at a time.

    A node is polled when it received its trigger, or any input while a step of it waits, or when
    the time it asked for has come, in the order of ``roles``: with many roles in one process,
    most have nothing to do at any moment.
    Another part of the process (the simulator's bridge) subscribes and publishes on the same bus
    and waits by turning this loop, so the roles step whenever it waits.
    """

    def __init__(self, bus: Bus, roles: Sequence[tuple[RoleContext, Role]],
                 heartbeat_period_s: float = HEARTBEAT_PERIOD_S) -> None:
        self.bus = bus
        self._received: set[_Node] = set()
        shared = SharedInputs(bus, SimClock(bus), self._received)
        self.nodes = [_Node(bus, ctx, role, self._received, shared) for ctx, role in roles]
        self.heartbeat_period_s = heartbeat_period_s
        now = time.monotonic()
        self._next_beat = now
        self._wake_at = {node: now for node in self.nodes}

    def wake(self) -> None:
        """End the loop's wait now (reentrant: a signal handler may call it)."""
        self.bus.wake()

    def turn(self, until: float) -> None:
        """Publish the heartbeats that are due, take the steps that are due or ready, then wait
        for the bus until ``until`` at most (or until a node or a heartbeat is due) and take in
        everything waiting."""
        now = time.monotonic()
        if now >= self._next_beat:
            for node in self.nodes:
                node.beat()
            self._next_beat = now + self.heartbeat_period_s
        wake_at, received = self._wake_at, self._received
        for node in self.nodes:
            if node in received or now >= wake_at[node]:
                wake_at[node] = node.poll(now)
        received.clear()
        self.bus.wait(min(until, self._next_beat, min(wake_at.values(), default=until)))


def run_roles(bus: Bus, roles: Sequence[tuple[RoleContext, Role]], shutdown: Shutdown,
              heartbeat_period_s: float = HEARTBEAT_PERIOD_S) -> None:
    """Run ``roles`` on ``bus`` (a :class:`NodeLoop`) until ``shutdown`` is requested."""
    loop = NodeLoop(bus, roles, heartbeat_period_s)
    shutdown.on_request(loop.wake)
    while not shutdown:
        loop.turn(time.monotonic() + IDLE_WAKE_S)
