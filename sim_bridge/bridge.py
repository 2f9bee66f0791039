"""The bridge process: plays trials of a scenario and talks to the robots' roles over zenoh.

Each tick it publishes, for every present robot, ``cross/sim/<team>/<robot>/{camera,imu,odometry}``,
then ``cross/sim/truth``, ``cross/sim/referee`` and last ``cross/sim/clock`` (the beat); it takes
``cross/<team>/<robot>/control/command`` and ``cross/<team>/<robot>/vision/head``. Every
``HEARTBEAT_PERIOD_S`` it publishes a :class:`~cross.messages.Heartbeat` on
``cross/sim/bridge/heartbeat`` counting the payloads it refused, which the manager shows in status.

- **lockstep**: physics steps once every present robot's command for the tick (``tick`` at least
  the tick of the sensors) has arrived, and its head for the tick if it sends heads, or when
  ``--tick-deadline-s`` passes; a missed deadline is counted, logged and reported in the trial's
  result line, and the late robot keeps its last command. With everything in time, a seed gives
  the same trajectory on every run.
- **realtime**: physics steps at wall-clock rate with the latest command of each robot.

A command's kick is used once: a robot whose command is reused (late, or realtime between
commands) walks on but does not kick again. At start-up the bridge re-publishes the first tick
until every present robot has answered once or ``--startup-timeout-s`` passes, so roles may start
after it. After the trials it has printed one JSON line per trial on stdout (``scenario``,
``seed``, ``trial``, ``outcome``, ``t_outcome_s``, ``deadline_misses`` and the ``--tag`` pairs)
and exits 0. Under a manager (``$CROSS_RUN_FOLDER`` set) it keeps ``bridge-progress.json`` in the
run folder, the next trial and tick, written as each trial ends: a bridge restarted within the same
launch (after a crash or a kill) goes on from the trial that was cut, never replaying a finished one,
and its ticks go on counting. SIGINT/SIGTERM abort the running trial (the referee says ``aborted``), close the
session and exit 0. The settings come from the flags, or from ``--params-json`` as the ``cross``
manager passes a compose file's parameters (see :class:`Params`). With ``--units-json`` (a
single-process launch) the robots' roles run inside this process on its session, as
:mod:`cross.multirole` would run them: same keys, same steps, messages handed over directly. User errors print one
``error:`` line and exit 2::

    python -m sim_bridge.bridge --scenario midfield --seed 1 --trials 10 --mode lockstep \\
        --absent red/1 --vision-noise 1.5 --record-dir runs/truth --tag strategy=qcbr
"""

from __future__ import annotations

import argparse
import contextlib
import itertools
import json
import logging
import os
import queue
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, TextIO

import msgspec
import zenoh

from cross import keys
from cross.codec import Decoder, encode, encoding_of, encoding_text
from cross.config import ConfigError, add_session_flags, session_config
from cross.messages import Camera, Clock, Command, Head, Heartbeat, Imu, Message, Odometry, Referee, Truth
from cross.multirole import Unit, build
from cross.node import HEARTBEAT_PERIOD_S, WAKE, NodeLoop
from cross.session import open_session
from cross.shutdown import Shutdown
from sim_bridge.constants import CONTROL_DT_S
from sim_bridge.results_stream import take_stdout_for_results
from sim_bridge.recording import Header, TruthRecorder, recording_path
from sim_bridge.scenario import Scenario, ScenarioError, load_scenario
from sim_bridge.trial import Observation, Trial

RESULT_FIELDS = ("scenario", "seed", "trial", "outcome", "t_outcome_s", "deadline_misses")
_WAKE_S = 0.1  # the longest a wait goes without looking at the stop request
_STARTUP_REPUBLISH_S = 0.25
_MISSES_LOGGED_IN_FULL = 10
PROGRESS_FILE = "bridge-progress.json"


class Progress(msgspec.Struct, kw_only=True):
    """Where a launch's trials stand: the next trial to play and the tick it starts at."""

    next_trial: int
    tick: int


def progress_path() -> Path | None:
    """The progress file of this launch's run folder, or None outside a manager."""
    folder = os.environ.get("CROSS_RUN_FOLDER")
    return Path(folder) / PROGRESS_FILE if folder else None


def load_progress(path: Path | None) -> Progress | None:
    """The saved progress, or None if there is none (or it cannot be read: then from the start)."""
    if path is None or not path.exists():
        return None
    try:
        return msgspec.json.decode(path.read_bytes(), type=Progress)
    except (OSError, msgspec.ValidationError, msgspec.DecodeError) as error:
        _log.warning("%s: unreadable (%s); playing from the first trial", path, error)
        return None


def save_progress(path: Path, progress: Progress) -> None:
    """Write ``progress`` atomically (temporary file, fsync, rename)."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(msgspec.json.encode(progress))
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)

_log = logging.getLogger("sim_bridge.bridge")


class UsageError(Exception):
    """A flag that cannot be used; one line for the user."""


@dataclass
class Commands:
    """The newest command and head of every robot, and which commands have already been used."""

    robots: list[str]
    latest: dict[str, Command] = field(default_factory=dict)
    heads: dict[str, Head] = field(default_factory=dict)
    _used: set[str] = field(default_factory=set)

    def put_command(self, robot: str, command: Command) -> None:
        held = self.latest.get(robot)
        if held is None or command.tick >= held.tick:
            self.latest[robot] = command
            self._used.discard(robot)

    def put_head(self, robot: str, head: Head) -> None:
        held = self.heads.get(robot)
        if held is None or head.tick >= held.tick:
            self.heads[robot] = head

    def missing(self, tick: int) -> list[str]:
        """Robots whose newest command is older than ``tick``, or whose newest head is, if they
        send heads (a robot whose vision steers the head sends one per tick)."""
        return [
            r for r in self.robots
            if r not in self.latest or self.latest[r].tick < tick or (r in self.heads and self.heads[r].tick < tick)
        ]

    def take(self) -> dict[str, Command]:
        """The commands to step with: each robot's newest, without its kick if already used."""
        taken = {}
        for robot, command in self.latest.items():
            if robot in self._used and command.kick_speed_mps > 0:
                command = msgspec.structs.replace(command, kick_speed_mps=0.0)
            taken[robot] = command
            self._used.add(robot)
        return taken


@dataclass(frozen=True)
class Options:
    scenario: Scenario
    seed: int
    first_trial: int
    trials: int
    mode: Literal["lockstep", "realtime"]
    absent: frozenset[str]
    vision_noise: float
    tick_deadline_s: float
    startup_timeout_s: float
    record_dir: Path | None
    tags: dict[str, str]


class Bridge:
    """The zenoh side: publishers of the sensors, subscribers of commands and heads.

    With ``roles`` (a hosted :class:`~cross.node.NodeLoop` on the same session: a single-process
    launch), the bridge and the roles hand each other their messages directly, and the bridge's
    waits run the roles' loop; zenoh still carries every message to and from other processes.
    """

    def __init__(self, session: zenoh.Session, robots: list[str], mode: Literal["lockstep", "realtime"],
                 roles: NodeLoop | None = None) -> None:
        self.mode = mode
        self.commands = Commands(robots)
        self._roles = roles
        self._inbox: queue.SimpleQueue = queue.SimpleQueue() if roles is None else roles.inbox
        self._decoder = Decoder(_log)
        # The lockstep beat must not lose a message when a loaded machine is slow to send (zenoh
        # drops by default); the truth is for viewers and may be dropped. In realtime the newest
        # value is what counts, as for the roles: blocking there would let one robot's dead link
        # stall the whole world for everyone until zenoh closes that link (seconds).
        congestion = zenoh.CongestionControl.BLOCK if mode == "lockstep" else zenoh.CongestionControl.DROP
        lossless = {"express": True, "congestion_control": congestion}
        self._sensors = {}
        self._routes: dict[str, tuple[str, type[Message]]] = {}
        for robot in robots:
            team, number = robot.split("/")
            self._sensors[robot] = tuple(
                _Publisher(session, keys.sim_key(team, number, name), cls, lossless, roles)
                for name, cls in (("camera", Camera), ("imu", Imu), ("odometry", Odometry))
            )
            self._routes[keys.data_key(team, number, "control", "command")] = (robot, Command)
            self._routes[keys.data_key(team, number, "vision", "head")] = (robot, Head)
        self._truth = _Publisher(session, keys.SIM_TRUTH, Truth, {"express": True}, roles)
        self._referee = _Publisher(session, keys.SIM_REFEREE, Referee, lossless, roles)
        self._clock = _Publisher(session, keys.SIM_CLOCK, Clock, lossless, roles)
        if roles is None:
            self._subscribers = [session.declare_subscriber(key, self._inbox.put) for key in self._routes]
        else:
            # zenoh brings only other processes' commands; the hosted roles' come from the loop
            self._subscribers = [session.declare_subscriber(key, self._hand_off(key), allowed_origin=zenoh.Locality.REMOTE)
                                 for key in self._routes]
            roles.attach(self, {key: key for key in self._routes})
        self._token = session.liveliness().declare_token(keys.SIM_LIVELINESS)
        # Its heartbeat, like a node's, carries what it refused: the manager shows it in status.
        self._heartbeat = session.declare_publisher(keys.SIM_HEARTBEAT, encoding=encoding_of(Heartbeat))
        self._beat_at = 0.0
        self._tick = -1
        self._inputs = self._ticks = 0

    def beat(self) -> None:
        """Publish the bridge's heartbeat if one is due (every HEARTBEAT_PERIOD_S of wall time)."""
        now = time.monotonic()
        if now < self._beat_at:
            return
        self._beat_at = now + HEARTBEAT_PERIOD_S
        self._heartbeat.put(encode(Heartbeat(
            tick=self._tick, stamp_ns=time.time_ns(), role="bridge", pid=os.getpid(), inputs=self._inputs,
            outputs=self._ticks, decode_errors=self._decoder.total_errors, steps=self._ticks)))

    def publish(self, obs: Observation, trial: int) -> None:
        """Every message of one tick; the clock goes last, as the beat that the tick is complete."""
        stamp = time.time_ns()
        for robot, (camera, imu, odometry) in self._sensors.items():
            if robot not in obs.cameras:
                continue
            for publisher, message in ((camera, obs.cameras[robot]), (imu, obs.imus[robot]),
                                       (odometry, obs.odometries[robot])):
                message.stamp_ns = stamp
                publisher.put(message)
        obs.truth.stamp_ns = obs.referee.stamp_ns = stamp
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

    def receive_until(self, wake_at: float) -> None:
        """Take in samples until the monotonic time ``wake_at`` (at most ``_WAKE_S`` from now) or
        until one arrives, and every sample already waiting; with hosted roles, one turn of their
        loop (which hands this bridge its samples)."""
        self.beat()
        until = min(wake_at, time.monotonic() + _WAKE_S)
        if self._roles is not None:
            self._roles.turn(until)
            return
        try:
            sample = self._inbox.get(timeout=max(0.0, until - time.monotonic()))
        except queue.Empty:
            return
        while sample is not None:
            if sample is not WAKE:
                self._take(sample)
            try:
                sample = self._inbox.get_nowait()
            except queue.Empty:
                sample = None

    def wake(self) -> None:
        """End the wait for commands now (reentrant: a signal handler may call it)."""
        self._inbox.put(WAKE)

    def _hand_off(self, key: str):
        def on_sample(sample: zenoh.Sample) -> None:
            self._inbox.put((self, key, sample))

        return on_sample

    def receive(self, name: str, sample: zenoh.Sample | tuple[str, bytes, str], now: float) -> None:
        """A sample the hosted roles' loop hands over (:class:`cross.node.Receiver`)."""
        self._take(sample)

    def _take(self, sample: zenoh.Sample | tuple[str, bytes, str]) -> None:
        self._inputs += 1
        if isinstance(sample, tuple):
            key, payload, encoding = sample
        else:
            key, payload, encoding = str(sample.key_expr), sample.payload.to_bytes(), str(sample.encoding)
        robot, cls = self._routes[key]
        message = self._decoder.decode(key, payload, cls, encoding)
        if isinstance(message, Command):
            self.commands.put_command(robot, message)
        elif isinstance(message, Head):
            self.commands.put_head(robot, message)


class _Publisher:
    """One key's zenoh publisher, which also hands each message to the hosted roles, if any."""

    def __init__(self, session: zenoh.Session, key: str, cls: type[Message], options: dict,
                 roles: NodeLoop | None) -> None:
        self.key, self.roles, self.encoding = key, roles, encoding_text(cls)
        self.publisher = session.declare_publisher(key, encoding=encoding_of(cls), **options)

    def put(self, message: Message) -> None:
        payload = encode(message)
        self.publisher.put(payload)
        if self.roles is not None:
            self.roles.deliver(self.key, payload, self.encoding)


class TrialRunner:
    """Plays the trials of :class:`Options` on a :class:`Bridge`."""

    def __init__(self, options: Options, bridge: Bridge, shutdown: Shutdown, out: TextIO) -> None:
        self.options, self.bridge, self.shutdown, self.out = options, bridge, shutdown, out
        self.tick = 0
        self.started = False
        self.total_misses = 0

    def run(self, progress: Path | None = None) -> None:
        """Plays ``trials`` trials, or trial after trial until stopped when ``trials`` is 0; with
        a ``progress`` file, from where an earlier bridge of the same launch left off."""
        first, count = self.options.first_trial, self.options.trials
        end = None if count == 0 else first + count
        saved = load_progress(progress)
        if saved is not None and saved.next_trial > first:
            _log.info("resuming at trial %d, tick %d (%s)", saved.next_trial, saved.tick, progress)
            first, self.tick = saved.next_trial, saved.tick
        trials = itertools.count(first) if end is None else range(first, end)
        for trial in trials:
            if self.shutdown:
                return
            if self._play(trial) and progress is not None:
                save_progress(progress, Progress(next_trial=trial + 1, tick=self.tick))

    def _play(self, number: int) -> bool:
        """Play trial ``number``; whether it reached an outcome (else it was aborted)."""
        options = self.options
        with Trial(options.scenario, options.seed, number, absent=options.absent,
                   vision_noise=options.vision_noise, first_tick=self.tick) as trial, \
                self._recorder(number) as recorder:
            obs = trial.reset()
            self._emit(obs, number, recorder)
            if not self.started:
                self._await_roles(obs, number)
                self.started = True
            misses = 0
            next_step_at = time.monotonic() + CONTROL_DT_S
            while trial.outcome is None and not self.shutdown:
                if options.mode == "lockstep":
                    misses += self._await_commands(obs.tick)
                else:
                    self._await_time(next_step_at)
                    next_step_at = max(next_step_at + CONTROL_DT_S, time.monotonic())
                if self.shutdown:
                    break
                obs = trial.step(self.bridge.commands.take(), self.bridge.commands.heads)
                self._emit(obs, number, recorder)
            self.tick = obs.tick + 1
            if trial.outcome is None:
                aborted = msgspec.structs.replace(obs.referee, state="finished", outcome="aborted",
                                                  t_outcome_s=obs.sim_time_s)
                self.bridge.publish_referee(aborted)
                _log.info("trial %d aborted at %.2f s", number, obs.sim_time_s)
                return False
            self._result(number, trial.outcome.kind, trial.outcome.t_s, misses)
            if recorder is not None:
                recorder.outcome(trial.outcome.kind, trial.outcome.t_s)
            return True

    def _recorder(self, number: int) -> TruthRecorder | contextlib.nullcontext[None]:
        options = self.options
        if options.record_dir is None:
            return contextlib.nullcontext(None)
        path = recording_path(options.record_dir, options.scenario.name, options.seed, number)
        return TruthRecorder(path, Header(scenario=options.scenario.name, seed=options.seed, trial=number,
                                          dt_s=CONTROL_DT_S, attacking_team=options.scenario.attacking_team))

    def _emit(self, obs: Observation, number: int, recorder: TruthRecorder | None) -> None:
        # recorded before publishing stamps the wall clock: recordings of a seed are identical files
        if recorder is not None:
            recorder.truth(obs.truth)
        self.bridge.publish(obs, number)

    def _await_roles(self, obs: Observation, number: int) -> None:
        """Re-publish the first tick until every robot answered once, or the start-up timeout."""
        deadline = time.monotonic() + self.options.startup_timeout_s
        commands = self.bridge.commands
        republish_at = time.monotonic() + _STARTUP_REPUBLISH_S
        while (missing := [r for r in commands.robots if r not in commands.latest]) and not self.shutdown:
            now = time.monotonic()
            if now >= deadline:
                _log.warning("start-up: no command from %s after %.1f s; playing without waiting",
                             ", ".join(missing), self.options.startup_timeout_s)
                return
            if now >= republish_at:
                self.bridge.publish(obs, number)
                republish_at = now + _STARTUP_REPUBLISH_S
            self.bridge.receive_until(min(deadline, republish_at))
        # heads of the first tick may come over other links than the commands: let them arrive
        # so that the first step sees the same heads in every run
        grace_until = time.monotonic() + _STARTUP_REPUBLISH_S
        while not self.shutdown and time.monotonic() < grace_until:
            self.bridge.receive_until(grace_until)
        _log.info("start-up: every robot answered")

    def _await_commands(self, tick: int) -> int:
        """Wait for every robot's command of ``tick``; 1 if the deadline passed first, else 0."""
        deadline = time.monotonic() + self.options.tick_deadline_s
        commands = self.bridge.commands
        while (missing := commands.missing(tick)) and not self.shutdown:
            if time.monotonic() >= deadline:
                self._missed(tick, missing)
                return 1
            self.bridge.receive_until(deadline)
        return 0

    def _await_time(self, step_at: float) -> None:
        while not self.shutdown and time.monotonic() < step_at:
            self.bridge.receive_until(step_at)

    def _missed(self, tick: int, missing: list[str]) -> None:
        self.total_misses += 1
        if self.total_misses <= _MISSES_LOGGED_IN_FULL or self.total_misses % 100 == 0:
            _log.warning("tick %d: stepped after the %.2f s deadline without the command of %s (%d misses so far)",
                         tick, self.options.tick_deadline_s, ", ".join(missing), self.total_misses)

    def _result(self, number: int, outcome: str, t_s: float, misses: int) -> None:
        options = self.options
        line = {"scenario": options.scenario.name, "seed": options.seed, "trial": number, "outcome": outcome,
                "t_outcome_s": round(t_s, 6), "deadline_misses": misses, **options.tags}
        try:
            self.out.write(json.dumps(line) + "\n")
            self.out.flush()
        except BrokenPipeError:  # nobody reads the results any more: playing on is pointless
            _log.warning("stdout closed: stopping after trial %d", number)
            self.shutdown.request()


def _robot_keys(scenario: Scenario) -> list[str]:
    return [placement.key for placement in scenario.robots]


class Params(msgspec.Struct, kw_only=True):
    """The bridge's settings as a compose file gives them (``--params-json``, the manager's way):
    the keys of the flags with underscores, ``tags`` as a table. Keys meant for other processes
    are ignored; a flag given on the command line wins over its key."""

    scenario: str | None = None
    seed: int = 0
    trials: int = 1
    first_trial: int = 0
    mode: Literal["lockstep", "realtime"] = "lockstep"
    absent: list[str] = []
    vision_noise: float = 1.0
    tick_deadline_s: float = 1.0
    startup_timeout_s: float = 60.0
    record_dir: str | None = None
    tags: dict[str, str] = {}


def _params(text: str) -> Params:
    try:
        raw = json.loads(text)
    except json.JSONDecodeError as error:
        raise UsageError(f"--params-json: not JSON ({error})") from None
    if not isinstance(raw, dict):
        raise UsageError("--params-json: expected a JSON object")
    try:
        return msgspec.convert({k: v for k, v in raw.items() if k in Params.__struct_fields__}, Params)
    except msgspec.ValidationError as error:
        raise UsageError(f"--params-json: {error}") from None


def _tags(items: list[str]) -> dict[str, str]:
    tags = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise UsageError(f"--tag {item!r}: expected KEY=VALUE")
        tags[name] = value
    return tags


def parse_options(args: argparse.Namespace) -> Options:
    """The options of the command line over those of ``--params-json``; raises ScenarioError or
    UsageError for a user error."""
    params = _params(args.params_json)
    given = {name: getattr(args, name) for name in Params.__struct_fields__ if name != "tags"}
    merged = msgspec.structs.replace(params, **{k: v for k, v in given.items() if v is not None})
    tags = _tags(args.tag) if args.tag is not None else merged.tags
    if merged.scenario is None:
        raise UsageError("--scenario: required (a packaged scenario name or a TOML file)")
    scenario = load_scenario(merged.scenario)
    robots = _robot_keys(scenario)
    for robot in merged.absent:
        if robot not in robots:
            raise UsageError(f"--absent {robot}: no such robot in scenario {scenario.name} (robots: {', '.join(robots)})")
    for name in tags:
        if name in RESULT_FIELDS:
            raise UsageError(f"--tag {name}: would hide the result field of that name")
    for flag, value in (("--seed", merged.seed), ("--first-trial", merged.first_trial), ("--trials", merged.trials)):
        if value < 0:
            raise UsageError(f"{flag} {value}: expected a number >= 0")
    for flag, value in (("--tick-deadline-s", merged.tick_deadline_s), ("--startup-timeout-s", merged.startup_timeout_s)):
        if not value > 0:
            raise UsageError(f"{flag} {value}: expected a positive number of seconds")
    if not merged.vision_noise >= 0:
        raise UsageError(f"--vision-noise {merged.vision_noise}: expected a factor >= 0")
    return Options(
        scenario=scenario, seed=merged.seed, first_trial=merged.first_trial, trials=merged.trials, mode=merged.mode,
        absent=frozenset(merged.absent), vision_noise=merged.vision_noise, tick_deadline_s=merged.tick_deadline_s,
        startup_timeout_s=merged.startup_timeout_s,
        record_dir=None if merged.record_dir is None else Path(merged.record_dir), tags=tags,
    )


def build_parser() -> argparse.ArgumentParser:
    """The flags; each defaults to None so that ``--params-json`` can give it (see :class:`Params`)."""
    parser = argparse.ArgumentParser(prog="python -m sim_bridge.bridge", description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", help="packaged scenario name (midfield, wing) or a TOML file (required)")
    parser.add_argument("--seed", type=int, help="the seed of every random draw (default 0)")
    parser.add_argument("--trials", type=int, help="how many trials to play; 0 plays until interrupted (default 1)")
    parser.add_argument("--first-trial", type=int, help="number of the first trial (default 0)")
    parser.add_argument("--mode", choices=("lockstep", "realtime"), help="default lockstep")
    parser.add_argument("--absent", action="append", metavar="TEAM/ROBOT",
                        help="leave this robot out of the world, e.g. red/1; repeatable")
    parser.add_argument("--vision-noise", type=float, help="camera noise factor (default 1.0)")
    parser.add_argument("--tick-deadline-s", type=float,
                        help="lockstep: longest wait for a tick's commands (default 1.0)")
    parser.add_argument("--startup-timeout-s", type=float,
                        help="longest wait for every robot's first command (default 60)")
    parser.add_argument("--record-dir", help="record each trial's truth stream into this folder")
    parser.add_argument("--tag", action="append", metavar="KEY=VALUE",
                        help="copied into every result line, e.g. strategy=qcbr; repeatable")
    parser.add_argument("--params-json", default="{}", help="the settings as a JSON object (the manager's way)")
    parser.add_argument("--units-json", default="[]",
                        help="roles to run inside this process, as cross.multirole takes them (a single-process launch)")
    add_session_flags(parser)
    return parser


def _units(text: str) -> list[Unit]:
    try:
        return msgspec.json.decode(text, type=list[Unit])
    except (msgspec.DecodeError, msgspec.ValidationError) as error:
        raise UsageError(f"--units-json: {error}") from None


def main(argv: Sequence[str] | None = None) -> int:
    """The bridge process (it takes file descriptor 1 over); returns the exit code."""
    logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    args = build_parser().parse_args(argv)
    results = take_stdout_for_results()
    try:
        options = parse_options(args)
        units = _units(args.units_json)
        cfg = session_config(args, metadata={"role": "bridge"})
        robots = [r for r in _robot_keys(options.scenario) if r not in options.absent]
        roles = build(units)
        shutdown = Shutdown().install()
        with open_session(cfg) as session:
            loop = NodeLoop(session, roles, hosted=True) if roles else None
            bridge = Bridge(session, robots, options.mode, loop)
            shutdown.on_request(bridge.wake)
            TrialRunner(options, bridge, shutdown, results).run(progress_path())
    except (ScenarioError, UsageError, ConfigError, keys.KeyChunkError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    finally:
        with contextlib.suppress(BrokenPipeError):
            results.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
