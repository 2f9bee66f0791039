"""The fault suite: faults injected into real matches (`cross launch`), each with its recovery time.

    python tests/faults/faults_suite.py [--short] [--json] [--seed N] [--compose FILE] [--no-netns]
        [--udp-links] [--only-deployment] [--keep]

Each fault kind runs against a match of ``tests/faults/data/match.toml`` (the simulator and two
blue robots of six role processes each, realtime) on a fresh loopback port, watched through a
zenoh client session on the match's hub:

- ``sigkill``: random roles SIGKILLed one after another (50, or 8 with ``--short``); recovery is
  the time until the manager reports that role running again under a new pid (its first
  heartbeat). The longest time any robot went without a command is measured over the run
  (target: under 3 s), and the match must complete.
- ``sigstop``: a role SIGSTOPped (hung); recovery is the time until it is killed and replaced
  (target: 3 s), and the stopped process must be gone.
- ``bad-input``: bursts of garbage (random bytes, NaN fields, other schemas) on the roles' input
  keys during play; every one must be counted in the heartbeats (``messages rejected``) and no
  role may die.
- ``bridge-kill``: the simulator bridge SIGKILLed mid-trial; recovery is the time until a new
  bridge publishes the clock again. The killed trial is recorded as ``aborted`` in the suite's
  ledger and the trial's rerun is its one counted result: a trial number is counted once.
- ``manager-kill``: the manager SIGKILLed; its roles must not linger (time until the last is
  gone), and a new manager on the same compose file and hub takes over (recovery: the time from
  the kill until the new manager runs every process).
- ``link-down`` (per-robot deployment in network namespaces, secure: every session authenticated,
  the team hub's access control on): the simulator host (``compose/sim_host.toml``) and one host per
  robot (``compose/robot.toml``, its own manager), joined by a bridge. The coordinator's link is
  cut for 10 s (``ip link set eth0 down``): ``takeover`` is the time until the other robot
  elects itself (target 3 s: the stamp of its first claim, the namespaces sharing the host's
  clock; when the hub hears that claim is in the notes, later by robot 2's lossy link),
  ``rejoin`` the time from the link back until the cut robot's team state reaches the hub again
  (target 3 s).
- ``delay-loss``: in the same match, robot 2 reaches the hub only through ``tests/netproxy.py``
  (100 ms delay, 20 % loss); recovered when its team states reach the hub to the end and the
  match completes; the number is how much longer robot 2's longest silence on the team channel
  is than robot 1's on its clean link (both fall silent between trials): 3 s over TCP alone (the
  default, reported as ``delay-loss tcp``); 1.5 s with ``--udp-links`` (``zenoh.best_effort_udp``:
  robot 2's UDP link through a UDP relay beside its TCP one), not the default yet: its link-down
  faults recover (cross.link_gate) and, since the gate repairs what it can of a UDP handshake
  (cross.link_flow), its delay-loss figure stayed under 1.5 s in every run made
  under load, and in four of five consecutive runs alone (1.53 s in the third: a lost
  open-ack the gate cannot repair; docs/operations.md).
  A rejoin its match's end cut short (the other robot silent within 3 s of the link's return)
  is not counted, and said so in the notes.
  Both skip, saying why, where namespaces cannot be created (``--only-deployment`` runs them alone).

The table: faults injected, recovered, recovery p50/p95/max per kind, trials lost (requested
trials without a counted result: must be 0), trials aborted and rerun, messages rejected. The
exit code is 0 when every fault recovered within its target and no trial was lost, else 1.
Every random choice comes from ``numpy.random.default_rng(seed)``; every wait is bounded.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cross import keys
from cross.codec import Decoder, encode, encoding_of
from cross.config import free_port
from cross.messages import Heartbeat, Pose, Status

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))  # run as a script: the suite's shared helpers
from netproxy import MAX_RTO_S  # noqa: E402
from process_tools import alive  # noqa: E402
from experiment.launch import launch  # noqa: E402
COMPOSE = HERE / "data" / "match.toml"
ROLES = ("vision", "localization", "decision", "planning", "control", "communication")
ROBOTS = (1, 2)
RECOVERY_TARGET_S = {"sigkill": 3.0, "sigstop": 3.0, "bridge-kill": 10.0, "manager-kill": 30.0,
                     "link-down takeover": 3.0, "link-down rejoin": 3.0, "delay-loss": 1.5, "delay-loss tcp": 3.0}
ROOT = HERE.parents[1]
SIM_HOST = HERE.parent.parent / "compose" / "sim_host.toml"
ROBOT_COMPOSE = ROOT / "compose" / "robot.toml"
HUB_PORT = 7447  # each namespace host has its own network stack: the port is free there
RELAY_PORT = 17447
RELAY_DELAY_S, RELAY_LOSS = 0.1, 0.2
# Over TCP a lost segment comes late, by a retransmission timeout backing off to netproxy's cap,
# and everything behind it waits. Robot 2 ticks on the simulator's clock, which crosses the same
# link: its longest silence the relay can cause is two crossings at the cap (the clock's way in,
# its state's way out). The TCP-only deployment (the default) reports its 3 s target. With
# zenoh.best_effort_udp (the suite's default) the clock, the sensors, the commands and the team
# channel cross a UDP link beside the TCP one, where a lost datagram costs one message and stalls
# nothing: the target and the test's bound are 1.5 s. The roles must not wait long for a
# lost same-tick input either: the robots get BEST_EFFORT_SYNC_DEADLINE_S.
TCP_LOSS_STALL_BOUND_S = 2 * (RELAY_DELAY_S + MAX_RTO_S)
UDP_LOSS_SILENCE_BOUND_S = 1.5
BEST_EFFORT_SYNC_DEADLINE_S = 0.15  # three ticks of 50 ms
LINK_DOWN_S = 10.0
COMMAND_GAP_TARGET_S = 3.0
MATCH_TIMEOUT_S = 400.0


def _until(predicate: Callable[[], object], timeout_s: float, every_s: float = 0.05):
    """The first truthy value of ``predicate`` within ``timeout_s``, else None."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if value := predicate():
            return value
        time.sleep(every_s)
    return None


@dataclass
class Ledger:
    """Trial results as the match reports them: each trial number counted once."""

    requested: int
    counted: dict[int, str] = field(default_factory=dict)  # trial -> outcome
    aborted: list[int] = field(default_factory=list)
    repeats: int = 0  # result lines for a trial already counted (a restarted bridge replaying it)
    lines: dict[int, dict] = field(default_factory=dict)  # trial -> the result line counted

    def result(self, line: dict) -> None:
        trial = int(line["trial"])
        if trial in self.counted:
            self.repeats += 1
        else:
            self.counted[trial] = line["outcome"]
            self.lines[trial] = line

    @property
    def lost(self) -> int:
        return sum(1 for trial in range(self.requested) if trial not in self.counted)


class Match:
    """One ``cross launch`` of the fault compose on a fresh hub port, watched over zenoh."""

    def __init__(self, compose: Path, folder: Path, ledger: Ledger, port: int | None = None,
                 sets: tuple[str, ...] = ()) -> None:
        self.port = port or free_port()
        self.ledger = ledger
        self.folder = folder
        self.stderr = open(folder / f"launch-{self.port}-{time.time_ns()}.err", "w")
        self._stack = contextlib.ExitStack()
        # the probe joins before the results are read: the few lines of start-up fit in the pipe
        self.launch = self._stack.enter_context(launch(
            compose, [f'run.folder="{folder}"', f"trials={ledger.requested}", *sets], port=self.port,
            stderr=self.stderr, stop_signal=signal.SIGTERM))
        self.hub, self.proc, self.session = self.launch.hub, self.launch.proc, self.launch.session
        threading.Thread(target=self._read_results, daemon=True).start()
        self.decoder = Decoder()
        self.commands: dict[str, deque[float]] = {}
        self.clock: deque[float] = deque()
        self.beats: dict[tuple[str, int], int] = {}  # (heartbeat key, pid) -> decode errors
        self._inbox: deque = deque()
        # undeclared when the session closes
        self._subscribers = [
            self.session.declare_subscriber(
                keys.data_pattern(role="control", topic="command"),
                lambda s: self._inbox.append(("command", str(s.key_expr), None, time.monotonic()))),
            self.session.declare_subscriber(
                keys.SIM_CLOCK, lambda s: self._inbox.append(("clock", None, None, time.monotonic()))),
            self.session.declare_subscriber(
                keys.HEARTBEATS,
                lambda s: self._inbox.append(("beat", str(s.key_expr), s.payload.to_bytes(), time.monotonic()))),
        ]

    def _read_results(self) -> None:
        for line in self.proc.stdout:
            if line.startswith("{"):
                with contextlib.suppress(ValueError, KeyError):
                    self.ledger.result(json.loads(line))

    def drain(self) -> None:
        """Take in what the subscribers handed off (on the caller's thread)."""
        while self._inbox:
            kind, key, payload, at = self._inbox.popleft()
            if kind == "command":
                self.commands.setdefault(key, deque()).append(at)
            elif kind == "clock":
                self.clock.append(at)
            elif (beat := self.decoder.decode(key, payload, Heartbeat)) is not None:
                self.beats[(key, beat.pid)] = beat.decode_errors

    def status(self) -> dict[str, object]:
        self.drain()
        for reply in self.session.get(keys.manager_status_key("*"), timeout=1.0):
            if reply.ok is not None:
                msg = self.decoder.decode("status", reply.ok.payload.to_bytes(), Status)
                if msg is not None and msg.pid == self.proc.pid:
                    return {p.name: p for p in msg.processes}
        return {}

    def running(self, name: str, not_pid: int | None = None):
        """The status of ``name`` when it runs (under another pid than ``not_pid``), else None."""
        entry = self.status().get(name)
        if entry is not None and entry.state == "running" and entry.pid != not_pid:
            return entry
        return None

    def all_running(self, timeout_s: float) -> dict | None:
        return _until(lambda: (s := self.status()) and all(p.state == "running" for p in s.values()) and s, timeout_s)

    @property
    def ended(self) -> bool:
        return self.proc.poll() is not None

    def rejected(self) -> int:
        self.drain()
        return sum(self.beats.values())

    def longest_command_gap_s(self) -> float:
        """The longest time a robot went without a command while the simulator played (its clock
        ticked): a gap counts up to the last clock tick inside it, so the pauses between trials,
        when nobody plays, do not."""
        self.drain()
        clock = np.array(self.clock)
        longest = 0.0
        for times in self.commands.values():
            for a, b in zip(times, list(times)[1:]):
                inside = clock[(clock > a) & (clock < b)]
                if inside.size:
                    longest = max(longest, float(inside[-1]) - a)
        return longest

    def wait_end(self, timeout_s: float) -> int | None:
        try:
            return self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            return None

    def close(self) -> None:
        """The probe closed and the launch stopped: SIGTERM, then SIGKILL to its group after 20 s."""
        self._stack.close()
        self.stderr.close()


@dataclass
class FaultRecovery:
    """What one kind of fault did: how often it was injected, how often and how fast the system
    recovered."""

    kind: str
    injected: int = 0
    recovered: int = 0
    recovery_s: list[float] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    slowest: tuple[float, str] = (0.0, "")  # the slowest recovery and what it was

    def row(self) -> dict:
        times = sorted(self.recovery_s)
        pct = (lambda q: round(float(np.percentile(times, q)), 3)) if times else (lambda q: None)
        return {"fault": self.kind, "injected": self.injected, "recovered": self.recovered,
                "p50_s": pct(50), "p95_s": pct(95), "max_s": round(max(times), 3) if times else None,
                "target_s": RECOVERY_TARGET_S.get(self.kind), "notes": "; ".join(self.notes)}

    @property
    def ok(self) -> bool:
        target = RECOVERY_TARGET_S.get(self.kind, math.inf)
        return self.injected == self.recovered and all(t <= target for t in self.recovery_s)


def _role_names() -> list[str]:
    return [f"blue-{robot}-{role}" for robot in ROBOTS for role in ROLES]


def _playing(match: Match, timeout_s: float = 120.0) -> bool:
    """Whether the match reached play: every process runs and commands flow."""
    if not match.all_running(timeout_s):
        return False
    return bool(_until(lambda: (match.drain(), len(match.commands) == len(ROBOTS))[1], timeout_s))


def sigkill(match: Match, rng: np.random.Generator, count: int, every_s: float) -> FaultRecovery:
    out = FaultRecovery("sigkill")
    names = _role_names()
    while out.injected < count and not match.ended:
        name = names[int(rng.integers(len(names)))]
        entry = match.running(name)
        if entry is None:
            time.sleep(0.1)
            continue
        os.kill(entry.pid, signal.SIGKILL)
        killed_at = time.monotonic()
        out.injected += 1
        if _until(lambda: match.running(name, not_pid=entry.pid), 15, 0.02):
            out.recovered += 1
            out.recovery_s.append(time.monotonic() - killed_at)
            out.slowest = max(out.slowest, (out.recovery_s[-1], name))
        elif match.ended:
            # the match's trials ended while the role came back: no manager is left to say
            # whether it did, so the kill is made again in the next match, not counted lost
            out.injected -= 1
            out.notes.append(f"a kill of {name} as its match ended, not counted")
        time.sleep(max(0.0, every_s - (time.monotonic() - killed_at)))
    return out


def sigstop(match: Match, rng: np.random.Generator) -> FaultRecovery:
    out = FaultRecovery("sigstop")
    name = _role_names()[int(rng.integers(len(ROLES) * len(ROBOTS)))]
    entry = _until(lambda: match.running(name), 30)
    if entry is None:
        out.notes.append(f"{name} never ran")
        return out
    os.kill(entry.pid, signal.SIGSTOP)
    stopped_at = time.monotonic()
    out.injected += 1
    if _until(lambda: match.running(name, not_pid=entry.pid), 15, 0.02):
        out.recovery_s.append(time.monotonic() - stopped_at)
        out.recovered += 1
    if alive(entry.pid):
        out.recovered -= 1
        out.notes.append(f"stopped {name} (pid {entry.pid}) was left behind")
        os.kill(entry.pid, signal.SIGKILL)
    out.notes.append(f"{name}")
    return out


def bad_input(match: Match, rng: np.random.Generator, bursts: int) -> tuple[FaultRecovery, int]:
    """Garbage on every robot's input keys; returns the outcome and the payloads sent."""
    out = FaultRecovery("bad-input")
    targets = [keys.sim_key("blue", r, s) for r in ROBOTS for s in ("camera", "imu", "odometry")]
    targets += [keys.data_key("blue", r, role, topic) for r in ROBOTS
                for role, topic in (("vision", "percepts"), ("localization", "pose"), ("decision", "intent"),
                                    ("planning", "motion"), ("communication", "team"))]
    nan_pose = encode(Pose(x_m=math.nan, y_m=math.inf, theta_rad=0.0))
    before = {name: entry.pid for name, entry in match.status().items()}
    sent = 0
    for _ in range(bursts):
        for key in targets:
            if rng.random() < 0.7:
                match.session.put(key, rng.bytes(int(rng.integers(1, 200))))
            else:
                match.session.put(key, nan_pose, encoding=encoding_of(Pose))
            sent += 1
        time.sleep(0.05)
    out.injected = sent
    after = match.all_running(10) or {}
    died = sorted(n for n, pid in before.items() if n != "sim" and (n not in after or after[n].pid != pid))
    if died:
        out.notes.append(f"restarted during bad input: {', '.join(died)}")
    else:
        out.recovered = sent  # every payload refused by a role that lived on
    return out, sent


def bridge_kill(match: Match) -> FaultRecovery:
    out = FaultRecovery("bridge-kill")
    entry = _until(lambda: match.running("sim"), 60)
    if entry is None or not _until(lambda: (match.drain(), match.clock)[1], 60):
        out.notes.append("the bridge never played")
        return out
    time.sleep(2.0)  # well inside the trial
    os.kill(entry.pid, signal.SIGKILL)
    killed_at = time.monotonic()
    out.injected += 1
    match.ledger.aborted.append(0)
    match.clock.clear()
    if _until(lambda: match.running("sim", not_pid=entry.pid), 30, 0.02) and \
            _until(lambda: (match.drain(), match.clock and match.clock[-1] > killed_at)[1], 60, 0.02):
        out.recovered += 1
        out.recovery_s.append(time.monotonic() - killed_at)
    return out


def manager_kill(compose: Path, folder: Path, ledger: Ledger, match: Match) -> tuple[FaultRecovery, Match]:
    out = FaultRecovery("manager-kill")
    status = match.all_running(120)
    if not status:
        out.notes.append("the match never ran")
        return out, match
    pids = [entry.pid for entry in status.values() if entry.pid]
    os.kill(match.proc.pid, signal.SIGKILL)
    killed_at = time.monotonic()
    out.injected += 1
    gone = _until(lambda: not any(alive(pid) for pid in pids), 20, 0.02)
    orphans_s = time.monotonic() - killed_at
    if not gone:
        out.notes.append(f"orphans left: {[pid for pid in pids if alive(pid)]}")
        for pid in pids:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
    else:
        out.notes.append(f"orphans gone after {orphans_s:.2f} s")
    match.proc.wait(10)
    match.close()
    successor = Match(compose, folder, ledger, port=match.port)
    if gone and successor.all_running(120):
        out.recovered += 1
        out.recovery_s.append(time.monotonic() - killed_at)
    return out, successor


def _wall(monotonic_s: float) -> float:
    """The wall-clock time of a ``time.monotonic()`` reading."""
    return time.time() - (time.monotonic() - monotonic_s)


def _utc(wall_s: float) -> str:
    return f"{time.strftime('%H:%M:%S', time.gmtime(wall_s))}.{int(wall_s % 1 * 10)}"


class TeamChannel:
    """The team channel as the simulator host hears it (``cross echo`` inside its namespace):
    (arrival time, robot, coordinator) per message."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self.raw: deque[tuple[float, str]] = deque()

        def read() -> None:
            for line in proc.stdout:
                self.raw.append((time.monotonic(), line))

        threading.Thread(target=read, daemon=True).start()

    def seen(self) -> list[tuple[float, int, int, float]]:
        """(arrival, robot, coordinator, the sender's stamp in wall-clock seconds) per message."""
        states = []
        for at, line in list(self.raw):
            if line.startswith("{"):
                msg = json.loads(line)["message"]
                states.append((at, msg["robot"], msg["coordinator"], msg["stamp_ns"] / 1e9))
        return states

    def first_claim(self, robot: int, after_wall_s: float) -> float | None:
        """The sender's stamp of the first state of ``robot`` claiming coordination after the
        wall-clock time ``after_wall_s``."""
        return min((stamp for _, r, c, stamp in self.seen() if r == robot and c == robot and stamp > after_wall_s),
                   default=None)

    def last_from(self, robot: int) -> tuple[float, int, int, float] | None:
        mine = [s for s in self.seen() if s[1] == robot]
        return mine[-1] if mine else None

    def keep(self, path: Path) -> None:
        """Each state's arrival and sender's stamp (UTC), robot and coordinator, one a line (to read
        beside the hubs' logs)."""
        path.write_text("".join(f"{_utc(_wall(at))}\t{robot}\t{coordinator}\t{_utc(stamp)}\n"
                                for at, robot, coordinator, stamp in self.seen()))

    def longest_silence_s(self, robot: int, since: float, cut: list[tuple[float, float]]) -> float:
        """The longest time ``robot`` was not heard after ``since``, leaving out the silences that
        overlap one of the ``cut`` windows of its own link (those are the link-down fault's)."""
        return self.longest_silence(robot, since, cut)[0]

    def longest_silence(self, robot: int, since: float, cut: list[tuple[float, float]]) -> tuple[float, float]:
        """:meth:`longest_silence_s` and the wall-clock time it began (to find it in the logs)."""
        times = [at for at, r, _, _ in self.seen() if r == robot and at >= since]
        gaps = [(b - a, a) for a, b in zip(times, times[1:])
                if not any(a <= end and b >= start for start, end in cut)]
        gap, began = max(gaps, default=(math.inf, time.monotonic()))
        return gap, _wall(began)


def deployment(net, folder: Path, cuts: int, udp: bool = False) -> tuple[list[FaultRecovery], Ledger]:
    """The secure per-robot deployment on ``net`` (a TeamNetwork of two robot hosts): ``cuts``
    link cuts of the coordinator, robot 2 behind the lossy relay (TCP, and with ``udp`` its
    best-effort UDP link beside, through a UDP relay on the same port), the match to completion."""
    from cross import security

    creds = folder / "credentials"
    security.make_credentials(creds, ["blue"])
    secure = ["--set", f'zenoh.credentials="{creds}"', *(["--set", "zenoh.best_effort_udp=true"] if udp else [])]
    # a role waits for a same-tick input a second by default: over a lossy best-effort link a
    # lost sensor would cost that wait, where a stale value is better (docs/operations.md)
    short_waits = ["--set", f"sync_deadline_s={BEST_EFFORT_SYNC_DEADLINE_S}"] if udp else []
    hub = f"tcp/{net.address('sim')}:{HUB_PORT}"
    ledger = Ledger(requested=cuts + 1)
    takeover, rejoin = FaultRecovery("link-down takeover"), FaultRecovery("link-down rejoin")
    lossy = FaultRecovery("delay-loss" if udp else "delay-loss tcp")
    started: list[subprocess.Popen] = []

    def start(host: str, argv: list[str], stdout=subprocess.PIPE) -> subprocess.Popen:
        err = open(folder / f"{host}-{len(started)}.err", "w")
        started.append(subprocess.Popen(net.command(host, argv), stdout=stdout, stderr=err, text=True,
                                        env={**os.environ, "PYTHONUNBUFFERED": "1"}))
        return started[-1]

    try:
        sim = start("sim", [sys.executable, "-m", "cross.cli", "launch", str(SIM_HOST), "--json", *secure,
                            "--set", f"trials={ledger.requested}", "--set", f'run.folder="{folder / "sim"}"'])
        results: deque[str] = deque()
        threading.Thread(target=lambda: [results.append(line) for line in sim.stdout], daemon=True).start()
        if not _until(lambda: net.can_connect("robot1", net.address("sim"), HUB_PORT), 60):
            takeover.notes.append("the team hub never listened")
            return [takeover, rejoin, lossy], ledger
        for seed, kind in ((5, []), (6, ["--udp"]))[:2 if udp else 1]:
            relay = start("robot2", [sys.executable, str(HERE.parent / "netproxy.py"), "--listen", f"127.0.0.1:{RELAY_PORT}",
                                     "--to", f"{net.address('sim')}:{HUB_PORT}", "--delay-ms", str(round(RELAY_DELAY_S * 1000)),
                                     "--loss", str(RELAY_LOSS), "--seed", str(seed), *kind])
            relay.stdout.readline()
        for robot, connect in ((1, hub), (2, f"tcp/127.0.0.1:{RELAY_PORT}")):
            start(f"robot{robot}", [
                sys.executable, "-m", "cross.cli", "launch", str(ROBOT_COMPOSE), *secure, *short_waits,
                "--set", f"run.name=blue-{robot}", "--set", f"robots.blue.robots=[{robot}]",
                "--set", f'zenoh.connect=["{connect}"]', "--set", f'run.folder="{folder / f"robot{robot}"}"'],
                stdout=open(folder / f"robot{robot}.out", "w"))  # zenoh's own log (RUST_LOG) is there
        team = TeamChannel(start("sim", [
            sys.executable, "-m", "cross.cli", "echo", "cross/blue/*/communication/team", "--json",
            "--zenoh-connect", hub, "--zenoh-credentials", str(security.credential_path(creds, "observer"))]))
        if not _until(lambda: team.last_from(1) and team.last_from(2), 120):
            takeover.notes.append("the robots never played")
            return [takeover, rejoin, lossy], ledger
        playing_since = time.monotonic()
        lossy_cuts: list[tuple[float, float]] = []
        clean_cuts: list[tuple[float, float]] = []
        for _ in range(cuts):
            agreed = _until(lambda: (a := team.last_from(1)) and (b := team.last_from(2))
                            and a[2] == b[2] and a[2] > 0 and a[0] > time.monotonic() - 1 and a[2], 60)
            if not agreed or sim.poll() is not None:
                takeover.notes.append("no agreed coordinator to cut")
                break
            cut, other = agreed, 3 - agreed
            net.link(f"robot{cut}", up=False)
            cut_at, cut_wall = time.monotonic(), time.time()
            takeover.injected += 1
            rejoin.injected += 1
            heard = _until(lambda: (s := team.last_from(other)) and s[0] > cut_at and s[2] == other and s[0],
                           LINK_DOWN_S, 0.02)
            # the first claim heard may be one sent before the cut, overtaken on robot 2's UDP
            # link by later states while its TCP link still held it: wait for one sent after
            elected = heard and _until(lambda: team.first_claim(other, cut_wall),
                                       max(0.0, cut_at + LINK_DOWN_S - time.monotonic()), 0.02)
            if heard and elected is not None:
                # when the other robot elected itself (its claim's stamp; the namespaces share
                # the host's clock), not when its claim crossed its own link (robot 2's is lossy)
                takeover.recovered += 1
                takeover.recovery_s.append(elected - cut_wall)
                takeover.notes.append(f"robot {other} elected after {elected - cut_wall:.2f} s, "
                                      f"heard at the hub after {heard - cut_at:.2f} s")
            time.sleep(max(0.0, cut_at + LINK_DOWN_S - time.monotonic()))
            net.link(f"robot{cut}", up=True)
            back_at = time.monotonic()
            (lossy_cuts if cut == 2 else clean_cuts).append((cut_at, back_at))
            back = _until(lambda: (s := team.last_from(cut)) and s[0] > back_at and s[0], 15, 0.02)
            if back:
                rejoin.recovered += 1
                rejoin.recovery_s.append(back - back_at)
            elif sim.poll() is not None and (s := team.last_from(3 - cut)) and \
                    s[0] < back_at + RECOVERY_TARGET_S["link-down rejoin"]:
                # the match ended (the other robot fell silent with the simulator) before a
                # rejoin could be seen: not a rejoin missed, nor one made
                rejoin.injected -= 1
                rejoin.notes.append(f"robot {cut}'s link came back {s[0] - back_at:.2f} s before its match "
                                    "ended: its rejoin not counted")
        code = sim.wait(MATCH_TIMEOUT_S)
        for line in results:
            if line.startswith("{"):
                ledger.result(json.loads(line))
        lossy.injected = 1
        last = team.last_from(2)
        # both robots fall silent between trials: what the lossy link adds is robot 2's longest
        # silence beyond robot 1's (whose link is clean), both without their link-down windows
        silence, began = team.longest_silence(2, playing_since, lossy_cuts)
        baseline = team.longest_silence_s(1, playing_since, clean_cuts)
        if code == 0 and last is not None and ledger.lost == 0:
            lossy.recovered = 1
            lossy.recovery_s.append(max(0.0, silence - baseline))
        cuts_said = ", ".join(f"robot {2 if (a, b) in lossy_cuts else 1} {_utc(_wall(a))}-{_utc(_wall(b))}"
                              for a, b in sorted(lossy_cuts + clean_cuts))
        lossy.notes.append(f"longest silence {silence:.2f} s behind the relay (from {_utc(began)} UTC), "
                           f"{baseline:.2f} s on a clean link; links cut (UTC): {cuts_said or 'none'}; "
                           f"match exit {code}, {len(ledger.counted)} trial(s): {sorted(ledger.counted.values())}")
        team.keep(folder / "team-channel.tsv")
        return [takeover, rejoin, lossy], ledger
    finally:
        for proc in reversed(started):
            if proc.poll() is None:
                proc.terminate()
                try:
                    proc.wait(20)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait(10)


def run_deployment(short: bool, folder: Path, udp: bool = False) -> tuple[list[FaultRecovery], Ledger | None, str]:
    """:func:`deployment` on a fresh team network; ``(outcomes, ledger, skip reason)``."""
    sys.path.insert(0, str(HERE.parent / "netns"))
    from netns_harness import NetnsUnavailable, TeamNetwork

    try:
        net = TeamNetwork(2)
    except NetnsUnavailable as exc:
        return [], None, f"network namespaces cannot be created here: {exc}"
    with net:
        outcomes, ledger = deployment(net, folder, cuts=1 if short else 3, udp=udp)
    return outcomes, ledger, ""


def run_suite(short: bool, seed: int, compose: Path, folder: Path, namespaces: bool = True, udp: bool = False) -> dict:
    rng = np.random.default_rng(seed)
    kills = 8 if short else 50
    trials_per_match = 2 if short else 6  # matches long enough for the kills
    outcomes: list[FaultRecovery] = []
    ledgers: list[Ledger] = []
    gaps: list[float] = []
    rejected = sent = 0
    attempts = 0
    kill_outcome = FaultRecovery("sigkill")
    # sigkill, sigstop and bad input in matches played to completion: what a match did not get
    # to before it ended is done in the next one
    stop_outcome: FaultRecovery | None = None
    noise: FaultRecovery | None = None
    while (kill_outcome.injected < kills or stop_outcome is None or noise is None) and attempts < 6:
        attempts += 1
        ledgers.append(Ledger(requested=trials_per_match))
        match = Match(compose, folder, ledgers[-1])
        try:
            if not _playing(match):
                kill_outcome.notes.append("a match never reached play")
                continue
            part = sigkill(match, rng, kills - kill_outcome.injected, every_s=1.0)
            kill_outcome.injected += part.injected
            kill_outcome.recovered += part.recovered
            kill_outcome.notes += part.notes
            kill_outcome.recovery_s += part.recovery_s
            kill_outcome.slowest = max(kill_outcome.slowest, part.slowest)
            if stop_outcome is None and not match.ended:
                stop_outcome = sigstop(match, rng)
            if noise is None and not match.ended:
                noise, sent = bad_input(match, rng, bursts=5 if short else 20)
            code = match.wait_end(MATCH_TIMEOUT_S)
            gaps.append(match.longest_command_gap_s())
            rejected += match.rejected()
            if code != 0:
                kill_outcome.notes.append(f"a match ended with {code}")
        finally:
            match.close()
    kill_outcome.notes.append(f"{attempts} match(es), longest command gap {max(gaps, default=0):.2f} s, "
                              f"slowest {kill_outcome.slowest[1]} {kill_outcome.slowest[0]:.2f} s, "
                              f"load average {os.getloadavg()[0]:.1f}")
    stop_outcome = stop_outcome or FaultRecovery("sigstop", notes=["no match lasted long enough"])
    noise = noise or FaultRecovery("bad-input", notes=["no match lasted long enough"])
    outcomes += [kill_outcome, stop_outcome, noise]
    noise.notes.append(f"{sent} sent; {rejected} refusals counted in heartbeats (a key read by n roles counts n times)")
    if rejected < sent:
        noise.recovered = 0
    # the bridge killed mid-trial: aborted, rerun, counted once
    bridge_ledger = Ledger(requested=1)
    match = Match(compose, folder, bridge_ledger)
    try:
        _playing(match)
        outcomes.append(bridge_kill(match))
        code = match.wait_end(MATCH_TIMEOUT_S)
        outcomes[-1].notes.append(f"match exit {code}, trials counted {len(bridge_ledger.counted)}, "
                                  f"aborted {len(bridge_ledger.aborted)}, repeats {bridge_ledger.repeats}")
    finally:
        match.close()
    # a manager killed, then replaced
    takeover_ledger = Ledger(requested=1)
    match = Match(compose, folder, takeover_ledger)
    try:
        outcome, match = manager_kill(compose, folder, takeover_ledger, match)
        outcomes.append(outcome)
        code = match.wait_end(MATCH_TIMEOUT_S)
        outcome.notes.append(f"successor's match exit {code}")
    finally:
        match.close()
    skipped = "not asked for (--no-netns)"
    if namespaces:
        deployed, deployed_ledger, skipped = run_deployment(short, folder, udp)
        outcomes += deployed
        if deployed_ledger is not None:
            ledgers.append(deployed_ledger)
    lost = sum(ledger.lost for ledger in [*ledgers, bridge_ledger, takeover_ledger])
    gap = max(gaps, default=math.inf)
    return {
        "faults": [o.row() for o in outcomes],
        "trials_lost": lost,
        "trials_aborted_and_rerun": len(bridge_ledger.aborted),
        "messages_rejected": rejected,
        "longest_command_gap_s": round(gap, 3),
        "skipped": skipped,
        "ok": all(o.ok for o in outcomes) and lost == 0 and gap <= COMMAND_GAP_TARGET_S,
    }


def deployment_report(short: bool, folder: Path, udp: bool) -> dict:
    """The report of the per-robot deployment faults alone (link-down, delay-loss)."""
    outcomes, ledger, skipped = run_deployment(short, folder, udp)
    lost = ledger.lost if ledger is not None else 0
    return {"faults": [o.row() for o in outcomes], "trials_lost": lost, "trials_aborted_and_rerun": 0,
            "messages_rejected": 0, "longest_command_gap_s": 0.0, "skipped": skipped,
            "ok": bool(outcomes) and all(o.ok for o in outcomes) and lost == 0}


def print_table(report: dict) -> None:
    head = f"{'fault':<20}{'injected':>9}{'recovered':>10}{'p50 s':>8}{'p95 s':>8}{'max s':>8}{'target s':>9}  notes"
    print(head)
    print("-" * len(head))
    for row in report["faults"]:
        cells = [("-" if row[k] is None else f"{row[k]:.2f}") for k in ("p50_s", "p95_s", "max_s", "target_s")]
        print(f"{row['fault']:<20}{row['injected']:>9}{row['recovered']:>10}" + "".join(f"{c:>8}" for c in cells[:3])
              + f"{cells[3]:>9}  {row['notes']}")
    print(f"trials lost: {report['trials_lost']} (must be 0); aborted and rerun: {report['trials_aborted_and_rerun']}; "
          f"messages rejected: {report['messages_rejected']}; longest command gap: {report['longest_command_gap_s']} s "
          f"(target {COMMAND_GAP_TARGET_S} s)")
    if report["skipped"]:
        print(f"link-down and delay-loss skipped: {report['skipped']}")
    print("PASS" if report["ok"] else "FAIL")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="faults_suite", description=__doc__.split("\n")[0])
    parser.add_argument("--short", action="store_true", help="the shortened form of `make test`")
    parser.add_argument("--json", action="store_true", help="print the report as one JSON line")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--compose", type=Path, default=COMPOSE)
    parser.add_argument("--no-netns", action="store_true", help="leave out the per-robot deployment faults")
    parser.add_argument("--udp-links", action="store_true",
                        help="the deployment with zenoh.best_effort_udp: robot 2's UDP link beside its TCP one (delay-loss target 1.5 s)")
    parser.add_argument("--only-deployment", action="store_true", help="only the per-robot deployment faults")
    parser.add_argument("--keep", action="store_true", help="keep the run folders and logs when it passes too")
    args = parser.parse_args(argv)
    folder = Path(tempfile.mkdtemp(prefix="qcbr-faults-"))
    if args.only_deployment:
        report = deployment_report(args.short, folder, udp=args.udp_links)
    else:
        report = run_suite(args.short, args.seed, args.compose, folder, namespaces=not args.no_netns,
                           udp=args.udp_links)
    if args.json:
        print(json.dumps(report))
    else:
        print_table(report)
    if report["ok"] and not args.keep:
        shutil.rmtree(folder, ignore_errors=True)
        return 0
    print(f"the matches' run folders and logs are kept in {folder}", file=sys.stderr)
    return 0 if report["ok"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
