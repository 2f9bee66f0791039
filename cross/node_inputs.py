"""What the nodes of one process share of their inputs: the simulator's tick, which ticks may be
taken in, and the synchronised inputs several of them read alike.

Several roles of one process often wait for the same synchronised input: every role for the
referee (its trials), a robot's vision, localization and planning for its odometry, three roles
for its IMU, its percepts and pose. Such an input is taken in once for them all: one
subscription, one check of its ticks, one history, which each of them reads (reading a
synchronised input changes nothing), and each is woken when a message arrives. What a role
consumes alone (a fifo, which its step drains; the input whose messages trigger its steps) stays
its own. In a single-process launch this halves the messages the shell hands over.
"""

from __future__ import annotations

from collections.abc import Sized
from typing import Protocol

from cross import keys
from cross.bus import Bus, decoder_for
from cross.channels import HISTORY_TICKS, Synchronised
from cross.codec import Decoder
from cross.messages import Message, Referee
from cross.role import Input

FUTURE_TICKS = 8
"""How far past the simulator's newest tick (:class:`SimClock`) a message's tick may be. Every
message of tick t derives from the sensors of tick t, published after the beat of t - 1; the
margin absorbs one link running late behind another, and a message beyond it is forged or
broken: refused, and counted with the refused payloads (a far-future tick would otherwise hold
a role's channels)."""
SILENT_S = 0.5
"""How long after the simulator's last message this process heard its tick still bounds others'
(:data:`FUTURE_TICKS`). The simulator steps on while a process hears nothing (a cut link, a
stopped process): ticks past the bound are then the simulator's own, and a bound kept would
refuse its sensors, the clock's only source, for good. Its sensors come every tick (50 ms in
real time, a tick deadline of 1 s in lockstep without a robot's command) and no step of the
simulator lasts this long, so while it plays the bound holds."""
DUPLICATE_GAP_S = 0.1
"""The shortest time between two steps a trigger key's same tick may cause (:class:`Freshness`)."""


class SimClock:
    """The simulator's newest tick this process heard (-1: none, e.g. on a real robot), and how
    often it went back (a restarted simulator counts again). Read from the referee, for the
    restarts, and from every message taken in on a simulator key, for the tick: the simulator
    publishes its sensors every tick, and every role reads one of them already (the bus takes a
    key in once for all its subscribers, so this costs no message of its own). The referee's
    own tick is never the clock's: in lockstep the referee in force goes out when it says
    something new, again when a role joins, and may be many ticks old; a process restarted
    mid-trial that took its tick for the simulator's would refuse every sensor since as ticked
    past the clock, and never step again."""

    def __init__(self, bus: Bus) -> None:
        self.tick, self.restarts = -1, 0
        self.heard_at = 0.0  # when a message on a simulator key was last taken in (monotonic s)
        self._referee_tick = -1
        self.in_force: dict[int, int] = {}
        """Per tick, the tick of the referee in force that the simulator's sensors named."""
        bus.subscribe(keys.SIM_REFEREE, Referee, self._beat, decoder_for("clock"))

    def _beat(self, key: str, referee: Referee, now: float) -> None:
        if referee.tick < self._referee_tick or self._referee_tick < 0:  # a restart, or the first: a new count
            self.restarts += 1
            self.in_force.clear()
            if self._referee_tick >= 0:
                self.tick = -1  # the new simulator's tick: its next sensor message tells
        self._referee_tick = referee.tick

    def hearing(self, key: str):
        """What to call with each message taken in on ``key``: :meth:`heard` on the simulator's
        sensors and clock, nothing elsewhere, nor on its referee (whose tick is no clock's)."""
        return self.heard if keys.is_sim_key(key) and key != keys.SIM_REFEREE else None

    def heard(self, message: Message, now: float) -> None:
        """A message on a simulator key was taken in (after its freshness check)."""
        self.heard_at = now
        tick = message.tick
        if tick > self.tick:
            self.tick = tick
        named = getattr(message, "referee_tick", -1)
        if named >= 0:
            in_force = self.in_force
            in_force[tick] = min(named, tick)  # a referee cannot be newer than the tick
            if len(in_force) > HISTORY_TICKS:
                del in_force[next(iter(in_force))]


class Freshness:
    """Which messages of an input's keys may be taken in."""

    def __init__(self, clock: SimClock) -> None:
        self.clock = clock
        # input key -> its newest tick, when it was last let in, the clock's restarts by then
        self._newest: dict[str, tuple[int, float, int]] = {}

    def admits(self, key: str, tick: int, now: float, trigger: bool) -> bool:
        """Not more than ``FUTURE_TICKS`` past the simulator's tick (if heard within
        ``SILENT_S``), and: a newer tick than its key's last, an older one once the simulator's
        ticks went back since (a new bridge; or no simulator), or the same tick again (on the
        trigger input at most every ``DUPLICATE_GAP_S``: the simulator repeats its first tick
        until every robot answered). Old ticks would otherwise overwrite a synchronised input's
        value of the tick it waits for and reset a role as if the simulator had restarted; a flood
        of repeated ticks would force steps."""
        clock = self.clock
        if tick < 0:
            return True
        if 0 <= clock.tick < tick - FUTURE_TICKS and now - clock.heard_at < SILENT_S:
            return False
        newest = self._newest
        last = newest.get(key)
        if last is None or tick > last[0]:  # the usual case: the next tick
            newest[key] = (tick, now, clock.restarts)
            return True
        if tick < last[0]:
            restarted = clock.tick < 0 or clock.restarts > last[2]
            if restarted:
                newest[key] = (tick, now, clock.restarts)
            return restarted
        if not trigger or now - last[1] >= DUPLICATE_GAP_S:
            newest[key] = (tick, now, clock.restarts)
            return True
        return False


def reads_referee(spec: Input) -> bool:
    """Whether ``spec`` is a role's referee input (synchronised on the simulator's referee): the
    shell resets the role by it, and reads the referee in force at the step's own tick."""
    return spec.type is Referee and spec.key == keys.SIM_REFEREE and spec.kind == "sync"


class Reader(Protocol):
    """What a shared input counts in each node that reads it, and sees of its waiting steps."""

    inputs: int
    refused: int
    pending: Sized  # the steps it has yet to take


class SharedInputs:
    """The synchronised inputs of one process's nodes, one per (key, type, publishers, lag)."""

    def __init__(self, bus: Bus, clock: SimClock, received: set) -> None:
        self.bus, self.clock, self.received = bus, clock, received
        self._inputs: dict[tuple, tuple[Synchronised, list[Reader]]] = {}

    def channel(self, spec: Input, reader: Reader, decoder: Decoder) -> Synchronised:
        """The history of ``spec`` that ``reader`` reads, taken in for every reader of it;
        ``decoder`` checks what comes from another session (the first reader's)."""
        shared = (spec.key, spec.type, tuple(spec.publishers), spec.lag)
        if shared not in self._inputs:
            in_force = reads_referee(spec) and spec.lag == 0 and not spec.publishers
            channel = RefereeInForce(self.clock) if in_force else Synchronised(spec.publishers or (spec.key,), spec.lag)
            self._inputs[shared] = (channel, [])
            self.bus.subscribe(spec.key, spec.type, self._receiver(*self._inputs[shared], spec.key), decoder)
        channel, readers = self._inputs[shared]
        readers.append(reader)
        return channel

    def _receiver(self, channel: Synchronised, readers: list[Reader], key: str):
        admits, push, received = Freshness(self.clock).admits, channel.push, self.received
        heard = self.clock.hearing(key)

        def receive(key: str, msg: Message, now: float) -> None:
            if not admits(key, msg.tick, now, False):
                for reader in readers:
                    reader.refused += 1
                return
            if heard is not None:
                heard(msg, now)
            push(key, msg)
            for reader in readers:
                reader.inputs += 1
                if reader.pending:  # a step of it may wait for this input
                    received.add(reader)

        return receive


class RefereeInForce(Synchronised):
    """The referee input's history (a synchronised input on ``cross/sim/referee``), read as the
    referee in force: the simulator publishes the referee when it says something new and names,
    in its sensors of every tick, the tick of the one in force (:class:`cross.messages.Odometry`,
    :attr:`SimClock.in_force`). The step of tick t reads that one, once a sensor of tick t named
    it (every role that reads the referee waits for one of its robot's sensors too); before any
    names one, or where none does (-1: no simulator), the referee of tick t itself, as any
    synchronised input."""

    def __init__(self, clock: SimClock) -> None:
        super().__init__((keys.SIM_REFEREE,), 0)
        self._in_force = clock.in_force
        self._referees = self._histories[0]

    def ready(self, tick: int) -> bool:
        named = self._in_force.get(tick, tick)
        return super().ready(tick) if named == tick else named in self._referees

    def first(self, tick: int) -> Message | None:
        return super().first(self._in_force.get(tick, tick))  # -1 (no tick) stays -1: the newest

    def missing(self, tick: int) -> list[str]:
        return super().missing(self._in_force.get(tick, tick))
