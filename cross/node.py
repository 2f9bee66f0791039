"""The node shell: runs roles' pure ``step`` on zenoh inputs and publishes their outputs.

A **role** is a plain object; the shell owns everything else (session, decoding, rates, heartbeat,
liveliness, shutdown), so the step runs unchanged alone, in its own process, or with other roles
in one process sharing one session. The Role protocol:

- ``name``: the role's key chunk (``vision``); the shell declares the liveliness token
  ``@cross/lv/<team>/<robot>/<name>`` and publishes a :class:`Heartbeat` on
  ``cross/<team>/<robot>/<name>/heartbeat``.
- ``inputs``: ``{name: Input(key, type, kind=...)}``. ``kind`` is ``"latest"`` (newest message or
  None), ``"fifo"`` (list of the messages since the last step), or ``"sync"`` (a dict
  ``{publisher key: message of tick t - lag}``: before stepping tick ``t`` the shell waits until
  each expected publisher has delivered it, or ``deadline_s`` passes, which is counted in the
  heartbeat's ``sync_timeouts`` and logged). The parameter ``sync_deadline_s``, when a role's
  parameters have it, replaces every sync deadline of that role: a launch that must be strictly
  lockstep on a loaded machine (a determinism test) sets it high, since a step taken at a
  deadline makes the run depend on timing.
- ``outputs``: ``{name: Output(key, type)}``.
- ``trigger``: ``Every(hz)`` (at a rate), or ``OnTick(input)`` (once per message on that input, with
  that message's tick: the lockstep beat; the step sees the triggering message as that input). In
  lockstep every triggering message gets its step, in order; in realtime (``mode = "realtime"``)
  a ``latest`` trigger input steps only on the newest message when several wait, as a late
  reader wants now, not then.
- ``step(tick, inputs) -> {output name: message}``: pure; returns what to publish now (possibly
  nothing). Messages whose ``tick`` is -1 get the step's tick, and ``stamp_ns`` 0 gets the clock.

A tiny example role, and how a module makes it runnable as ``python -m mypkg.doubler --team blue
--robot 1`` and by ``cross.multirole``::

    class Doubler:
        name = "doubler"

        def __init__(self, ctx: RoleContext):
            self.inputs = {"odometry": Input(sim_key(ctx.team, ctx.robot, "odometry"), Odometry)}
            self.outputs = {"pose": Output(data_key(ctx.team, ctx.robot, "doubler", "pose"), Pose)}
            self.trigger = OnTick("odometry")

        def step(self, tick, inputs):
            odo = inputs["odometry"]
            return {"pose": Pose(x_m=2 * odo.x_m, y_m=2 * odo.y_m, theta_rad=odo.theta_rad)}

    def make_role(ctx: RoleContext) -> Doubler:
        return Doubler(ctx)

    if __name__ == "__main__":
        raise SystemExit(main(make_role))

Callbacks from zenoh only hand samples to one queue per process; decoding and steps run on the
main thread, one role at a time, so a role never needs a lock.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import queue
import statistics
import sys
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, NoReturn, Protocol

import msgspec
import zenoh

from cross import keys
from cross.channels import Fifo, LatestValue, Synchronised
from cross.codec import Decoder, encode, encoding_of, encoding_text
from cross.config import ConfigError, SessionConfig, add_session_flags, session_config
from cross.messages import Heartbeat, Message
from cross.session import open_session
from cross.shutdown import Shutdown

HEARTBEAT_PERIOD_S = 0.25
_IDLE_WAKE_S = 0.05  # how often an idle loop looks at the stop request
WAKE = object()  # put in an inbox to end its wait (a stop was requested), carries nothing
_STEP_TIMES_KEPT = 256
_log = logging.getLogger("cross.node")


@dataclass(frozen=True)
class Input:
    """One input of a role (see the module docstring for ``kind``)."""

    key: str
    type: type[Message]
    kind: Literal["latest", "fifo", "sync"] = "latest"
    publishers: tuple[str, ...] = ()  # sync: the concrete keys waited for; default (key,)
    lag: int = 0  # sync: the step for tick t uses each publisher's message of tick t - lag
    deadline_s: float = 1.0  # sync: how long a step waits for a late publisher
    capacity: int = 256  # fifo: messages kept between two steps


@dataclass(frozen=True)
class Output:
    """One output of a role: where its messages go, and their type."""

    key: str
    type: type[Message]


@dataclass(frozen=True)
class Every:
    """Step at a fixed rate."""

    hz: float


@dataclass(frozen=True)
class OnTick:
    """Step once per message arriving on input ``input``, with that message's tick."""

    input: str


class Role(Protocol):
    name: str
    inputs: Mapping[str, Input]
    outputs: Mapping[str, Output]
    trigger: Every | OnTick

    def step(self, tick: int, inputs: Mapping[str, Any]) -> Mapping[str, Message]: ...


@dataclass(frozen=True)
class RoleContext:
    """What a role is built from: whose it is, its parameters from the compose file, and the run
    mode (the compose file's ``run.mode``, also found as ``params["mode"]``)."""

    team: str
    robot: int
    params: Mapping[str, Any] = field(default_factory=dict)
    mode: Literal["lockstep", "realtime"] = "lockstep"


RoleFactory = Callable[[RoleContext], Role]


class Receiver(Protocol):
    """What the inbox hands a sample to: a node, or another part of the process that attached
    to the loop (:meth:`NodeLoop.attach`)."""

    def receive(self, name: str, sample: zenoh.Sample | tuple[str, bytes, str], now: float) -> None: ...


class _Node:
    """One role inside a shell: its channels, publishers, pending steps and counters."""

    def __init__(self, session: zenoh.Session, ctx: RoleContext, role: Role, inbox: queue.SimpleQueue,
                 shared: bool = False):
        """``shared``: other nodes run in this process on the same session; they hand each other
        their messages directly (:meth:`route_locally`), so zenoh brings this node only the
        messages of other sessions."""
        self.ctx, self.role = ctx, role
        self.inbox = inbox
        self._check(role)
        self.deadline_s = self._deadlines(role, ctx.params)
        self.decoder = Decoder(logging.getLogger(f"cross.node.{role.name}"))
        self.channels: dict[str, LatestValue | Fifo | Synchronised] = {}
        for name, spec in role.inputs.items():
            if spec.kind == "sync":
                self.channels[name] = Synchronised(spec.publishers or (spec.key,), spec.lag)
            elif spec.kind == "fifo":
                self.channels[name] = Fifo(spec.capacity)
            else:
                self.channels[name] = LatestValue()
        self._synchronised = [(name, c) for name, c in self.channels.items() if isinstance(c, Synchronised)]
        self._types = {name: spec.type for name, spec in role.inputs.items()}
        self._trigger_input = role.trigger.input if isinstance(role.trigger, OnTick) else None
        # Lockstep must lose nothing (a dropped output stalls the chain until a deadline and makes
        # the run depend on timing), so publishers block under congestion; realtime prefers the
        # newest value and lets zenoh drop.
        congestion = zenoh.CongestionControl.BLOCK if ctx.mode == "lockstep" else zenoh.CongestionControl.DROP
        self.publishers = {
            name: session.declare_publisher(spec.key, encoding=encoding_of(spec.type), express=True,
                                            congestion_control=congestion)
            for name, spec in role.outputs.items()
        }
        self.heartbeat = session.declare_publisher(
            keys.heartbeat_key(ctx.team, ctx.robot, role.name), encoding=encoding_of(Heartbeat)
        )
        coalesce = ctx.mode == "realtime" and isinstance(role.trigger, OnTick) \
            and role.inputs[role.trigger.input].kind == "latest"
        self.pending: deque[tuple[int, Message, float]] = deque(
            maxlen=1 if coalesce or isinstance(role.trigger, Every) else role.inputs[role.trigger.input].capacity
        )
        self.next_due = time.monotonic()
        self.inputs = self.outputs = self.steps = self.sync_timeouts = 0
        self.last_tick = -1
        self.step_us: deque[float] = deque(maxlen=_STEP_TIMES_KEPT)
        self.step_us_max = 0.0
        origin = zenoh.Locality.REMOTE if shared else zenoh.Locality.ANY
        self.subscribers = [
            session.declare_subscriber(spec.key, self._hand_off(inbox, name), allowed_origin=origin)
            for name, spec in role.inputs.items()
        ]
        self.local: dict[str, list[tuple[Receiver, str]]] = {}  # output -> (receiver, input) in this process
        self._encodings = {name: encoding_text(spec.type) for name, spec in role.outputs.items()}
        # Declared last: a live token means the role is listening.
        self.token = session.liveliness().declare_token(keys.liveliness_key(ctx.team, ctx.robot, role.name))

    @staticmethod
    def _check(role: Role) -> None:
        keys.chunk(role.name, "role name")
        if isinstance(role.trigger, OnTick) and role.trigger.input not in role.inputs:
            raise ValueError(f"role {role.name}: trigger input {role.trigger.input!r} is not one of its inputs")
        if isinstance(role.trigger, Every) and not role.trigger.hz > 0:
            raise ValueError(f"role {role.name}: rate {role.trigger.hz} Hz is not positive")

    @staticmethod
    def _deadlines(role: Role, params: Mapping[str, Any]) -> dict[str, float]:
        override = params.get("sync_deadline_s")
        if override is not None and (isinstance(override, bool) or not isinstance(override, (int, float))
                                     or not 0 < override < math.inf):
            raise ConfigError(f"role {role.name}: params.sync_deadline_s: expected a positive number, got {override!r}")
        return {name: spec.deadline_s if override is None else float(override)
                for name, spec in role.inputs.items()}

    def _hand_off(self, inbox: queue.SimpleQueue, name: str) -> Callable[[zenoh.Sample], None]:
        def on_sample(sample: zenoh.Sample) -> None:
            inbox.put((self, name, sample))

        return on_sample

    def route_locally(self, inputs: Sequence[tuple[Receiver, str, str]]) -> None:
        """Find, for each output, which of the process's ``inputs`` (``(receiver, input name, key
        expression)``, this node's own included) its key matches: :meth:`_step` hands them the
        message itself, as zenoh would have."""
        for name, out in self.role.outputs.items():
            published = zenoh.KeyExpr(out.key)
            self.local[name] = [(receiver, input_name) for receiver, input_name, key in inputs
                                if zenoh.KeyExpr(key).intersects(published)]

    def receive(self, name: str, sample: zenoh.Sample | tuple[str, bytes, str], now: float) -> None:
        """Decode one sample of input ``name`` into its channel (and the trigger, if it is one);
        a sample from a node of this process comes as ``(key, payload, encoding)``."""
        if isinstance(sample, tuple):
            key, payload, encoding = sample
        else:
            key, payload, encoding = str(sample.key_expr), sample.payload.to_bytes(), str(sample.encoding)
        msg = self.decoder.decode(key, payload, self._types[name], encoding)
        if msg is None:
            return
        self.inputs += 1
        self.channels[name].push(key, msg)
        if name == self._trigger_input:
            self.pending.append((msg.tick, msg, now))

    def poll(self, now: float) -> float:
        """Take every step that is due and ready; returns when this node next needs a look."""
        trigger = self.role.trigger
        if isinstance(trigger, Every):
            if now >= self.next_due:
                self._step(self._tick_of_latest(), None, None)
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
            self._step(tick, trigger.input, msg)
        return now + _IDLE_WAKE_S

    def _waiting_sync(self, tick: int) -> list[str]:
        if tick < 0:
            return []
        return [name for name, channel in self._synchronised if not channel.ready(tick)]

    def _tick_of_latest(self) -> int:
        ticks = [c.value.tick for c in self.channels.values() if isinstance(c, LatestValue) and c.value]
        return max(ticks, default=-1)

    def _step(self, tick: int, trigger_input: str | None, trigger_msg: Message | None) -> None:
        values: dict[str, Any] = {}
        for name, channel in self.channels.items():
            if name == trigger_input:
                values[name] = [trigger_msg] if isinstance(channel, Fifo) else trigger_msg
            elif isinstance(channel, Synchronised):
                values[name] = channel.value(tick)
            elif isinstance(channel, Fifo):
                values[name] = channel.drain()
            else:
                values[name] = channel.value
        start = time.perf_counter_ns()
        produced = self.role.step(tick, values)
        elapsed_us = (time.perf_counter_ns() - start) / 1000.0
        self.step_us.append(elapsed_us)
        self.step_us_max = max(self.step_us_max, elapsed_us)
        self.steps += 1
        self.last_tick = max(self.last_tick, tick) if tick >= 0 else self.last_tick
        stamp = time.time_ns()
        for name, msg in produced.items():
            if msg.tick == -1:
                msg.tick = tick
            if msg.stamp_ns == 0:
                msg.stamp_ns = stamp
            payload = encode(msg)
            self.publishers[name].put(payload)
            if local := self.local.get(name):
                handed = (self.role.outputs[name].key, payload, self._encodings[name])
                for node, input_name in local:
                    self.inbox.put((node, input_name, handed))
            self.outputs += 1

    def beat(self) -> None:
        """Publish this node's heartbeat."""
        self.heartbeat.put(
            encode(
                Heartbeat(
                    tick=self.last_tick, stamp_ns=time.time_ns(), role=self.role.name, pid=os.getpid(),
                    inputs=self.inputs, outputs=self.outputs, decode_errors=self.decoder.total_errors,
                    steps=self.steps, step_us_p50=statistics.median(self.step_us) if self.step_us else 0.0,
                    step_us_max=self.step_us_max, sync_timeouts=self.sync_timeouts,
                )
            )
        )


class NodeLoop:
    """Roles on one session, in one thread: the node shell's loop, one turn at a time.

    Every role gets its channels, publishers, heartbeat and liveliness token. A node is polled
    when it received something or when the time it asked for has come, in the order of ``roles``:
    with many roles in one process, most have nothing to do at any moment. With several roles, or
    ``hosted`` (another part of this process attaches to the loop), the parts of the process hand
    each other their messages directly (still publishing them on zenoh for everyone else), which
    spares each message a trip through zenoh's threads and back; zenoh then brings the nodes only
    the messages of other sessions.
    """

    def __init__(self, session: zenoh.Session, roles: Sequence[tuple[RoleContext, Role]],
                 heartbeat_period_s: float = HEARTBEAT_PERIOD_S, hosted: bool = False) -> None:
        self.inbox: queue.SimpleQueue = queue.SimpleQueue()
        self.shared = len(roles) > 1 or hosted
        self.nodes = [_Node(session, ctx, role, self.inbox, self.shared) for ctx, role in roles]
        self._inputs: list[tuple[Receiver, str, str]] = [
            (node, name, spec.key) for node in self.nodes for name, spec in node.role.inputs.items()]
        self._delivery: dict[str, list[tuple[Receiver, str]]] = {}
        self._route()
        self.heartbeat_period_s = heartbeat_period_s
        now = time.monotonic()
        self._next_beat = now
        self._wake_at = {node: now for node in self.nodes}
        self._received: set[_Node] = set()

    def attach(self, receiver: Receiver, inputs: Mapping[str, str]) -> None:
        """Hand ``receiver`` every message that a node of this loop publishes on one of the keys
        of ``inputs`` (``{input name: key expression}``), as ``receiver.receive(name, (key,
        payload, encoding), now)``; the receiver's own zenoh subscribers should take only remote
        samples, which it may put in :attr:`inbox` as ``(receiver, name, sample)``."""
        if not self.shared:
            raise ValueError("attach: this loop was not made hosted, so its nodes take local samples from zenoh too")
        self._inputs += [(receiver, name, key) for name, key in inputs.items()]
        self._delivery.clear()
        self._route()

    def _route(self) -> None:
        if self.shared:
            for node in self.nodes:
                node.route_locally(self._inputs)

    def deliver(self, key: str, payload: bytes, encoding: str) -> None:
        """Hand a message published in this process outside the nodes (by a receiver that
        attached) to every node input whose key matches ``key``, as zenoh would have."""
        targets = self._delivery.get(key)
        if targets is None:
            published = zenoh.KeyExpr(key)
            targets = self._delivery[key] = [(r, name) for r, name, k in self._inputs
                                             if isinstance(r, _Node) and zenoh.KeyExpr(k).intersects(published)]
        handed = (key, payload, encoding)
        for receiver, name in targets:
            self.inbox.put((receiver, name, handed))

    def wake(self) -> None:
        """End the loop's wait now (reentrant: a signal handler may call it)."""
        self.inbox.put(WAKE)

    def turn(self, until: float) -> None:
        """Publish the heartbeats that are due, take the steps that are due or ready, then wait
        for the inbox until ``until`` at most (or until a node or a heartbeat is due) and take in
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
        wake = min(until, self._next_beat, min(wake_at.values(), default=until))
        try:
            item = self.inbox.get(timeout=max(0.0, wake - time.monotonic()))
        except queue.Empty:
            return
        now = time.monotonic()
        while item is not None:
            if item is not WAKE:
                receiver, name, sample = item
                receiver.receive(name, sample, now)
                if isinstance(receiver, _Node):
                    received.add(receiver)
            try:
                item = self.inbox.get_nowait()
            except queue.Empty:
                item = None


def run_roles(
    session: zenoh.Session,
    roles: Sequence[tuple[RoleContext, Role]],
    shutdown: Shutdown,
    heartbeat_period_s: float = HEARTBEAT_PERIOD_S,
) -> None:
    """Run ``roles`` on ``session`` (a :class:`NodeLoop`) until ``shutdown`` is requested."""
    loop = NodeLoop(session, roles, heartbeat_period_s)
    shutdown.on_request(loop.wake)
    while not shutdown:
        loop.turn(time.monotonic() + _IDLE_WAKE_S)


def _param_value(text: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def role_arguments(parser: argparse.ArgumentParser) -> None:
    """The flags of a role process: ``--team``, ``--robot``, ``--params-json``, ``--param`` and the
    session flags."""
    parser.add_argument("--team", required=True, help="team name, e.g. blue")
    parser.add_argument("--robot", required=True, type=int, help="robot number, e.g. 1")
    parser.add_argument("--params-json", default="{}", help="the role's parameters as a JSON object")
    parser.add_argument(
        "--param", action="append", default=[], metavar="KEY=VALUE",
        help="one parameter (VALUE read as JSON when it parses, else as text); repeatable",
    )
    parser.add_argument("--heartbeat-period-s", type=float, default=HEARTBEAT_PERIOD_S)
    add_session_flags(parser)


def context_from(args: argparse.Namespace) -> RoleContext:
    """The role context that :func:`role_arguments` flags describe; raises ConfigError if bad."""
    try:
        params = json.loads(args.params_json)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"--params-json: not JSON ({exc})") from None
    if not isinstance(params, dict):
        raise ConfigError("--params-json: expected a JSON object")
    for item in args.param:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise ConfigError(f"--param {item!r}: expected KEY=VALUE")
        params[name] = _param_value(value)
    keys.team_chunk(args.team)
    keys.robot_chunk(args.robot)
    return RoleContext(team=args.team, robot=args.robot, params=params, mode=run_mode(params))


def run_mode(params: Mapping[str, Any]) -> Literal["lockstep", "realtime"]:
    """The run mode that ``params["mode"]`` names (default lockstep); raises ConfigError if bad."""
    mode = params.get("mode", "lockstep")
    if mode not in ("lockstep", "realtime"):
        raise ConfigError(f"params.mode: {mode!r} is not lockstep or realtime")
    return mode


def serve(roles: Sequence[tuple[RoleContext, Role]], cfg: SessionConfig, heartbeat_period_s: float) -> None:
    """Open the session of ``cfg``, run ``roles`` on it until SIGINT/SIGTERM, close it."""
    shutdown = Shutdown().install()
    with open_session(cfg) as session:
        run_roles(session, roles, shutdown, heartbeat_period_s)


def leave_process(code: int) -> NoReturn:
    """End this process at once with ``code``, after flushing logs, stdout and stderr.

    Only for a process whose session is already closed (after :func:`serve`): the interpreter's
    own teardown (zenoh's runtime threads, numpy and other finalisers) adds 0.1-1.4 s per process
    on a loaded machine, which a launch stopping its 24 role processes one after another paid
    in series. Nothing is left to finalise by then: every file the shell wrote is flushed here.
    """
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed or broken pipe: nothing more can be said
            pass
    os._exit(code)


def main(make_role: RoleFactory, argv: Sequence[str] | None = None) -> int:
    """Command-line entry of a one-role process; returns the exit code (2 for a user error).

    After serving, the process ends through :func:`leave_process` (exit code 0) instead of
    returning, so a stop takes tens of milliseconds instead of up to a second or so.
    """
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    parser = argparse.ArgumentParser(description="Run one role under the cross node shell.")
    role_arguments(parser)
    args = parser.parse_args(argv)
    try:
        ctx = context_from(args)
        role = make_role(ctx)
        cfg = session_config(args, metadata={"team": ctx.team, "robot": str(ctx.robot), "role": role.name})
        serve([(ctx, role)], cfg, args.heartbeat_period_s)
    except (ConfigError, keys.KeyChunkError, msgspec.ValidationError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    leave_process(0)
