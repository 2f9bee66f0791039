"""``cross doctor``: whether the team network is healthy, seen from this host.

From any host that reaches the hub (``--connect``/``--zenoh-connect``, default
``tcp/127.0.0.1:7447``; a secure hub wants ``--zenoh-credentials``, best the observer's, which
sees every team), it checks:

1. that the hub is reachable (a TCP connection to each ``tcp/`` endpoint) and accepts a session
   with these credentials;
2. which robots and roles are live (liveliness tokens ``@cross/lv/<team>/<robot>/<role>``, and
   the simulator's and managers' tokens), and that every robot named by ``--expect`` is;
3. that every process a manager runs is running or starting (its status);
4. every sender's clock against this host's, from the ``stamp_ns`` of the heartbeats heard for
   ``--listen-s``: a clock more than ``--max-skew-s`` away is flagged.

It prints what it found, then one ``problem: ...; fix: ...`` line per problem, and exits 1 when
there is one, else 0. Bad arguments print one ``error:`` line and exit 2.
"""

from __future__ import annotations

import argparse
import math
import queue
import socket
import sys
import time
from collections.abc import Sequence
from typing import IO, NoReturn

import msgspec
import zenoh

from cross import keys
from cross.codec import Decoder
from cross.config import ConfigError, SessionConfig
from cross.messages import Heartbeat, Status
from cross.session import open_session, zenoh_config

LISTEN_S = 1.5  # heartbeats come every 0.25 s: several from each role
MAX_SKEW_S = 0.5
PROBE_TIMEOUT_S = 2.0
QUERY_TIMEOUT_S = 2.0
_TOKENS = "@cross/lv/"
_HEALTHY = ("running", "starting")


class Problem(msgspec.Struct, frozen=True):
    """One thing wrong, and what to do about it."""

    what: str
    fix: str

    def line(self) -> str:
        return f"problem: {self.what}; fix: {self.fix}"


class Findings(msgspec.Struct, kw_only=True):
    """What the doctor saw: live roles by robot (``blue/1``), other live tokens (``sim/bridge``),
    the managers' statuses, each sender's clock offset from this host's, and the problems."""

    hub: str
    session_open: bool = False
    robots: dict[str, set[str]] = {}
    others: set[str] = set()
    statuses: list[Status] = []
    offsets_s: dict[str, float] = {}
    problems: list[Problem] = []


def parse_expect(text: str) -> list[str]:
    """``blue/1,blue/2`` as ``["blue/1", "blue/2"]``; raises ArgumentTypeError naming a bad item."""
    robots = []
    for item in (part.strip() for part in text.split(",")):
        team, sep, robot = item.partition("/")
        try:
            if not sep:
                raise keys.KeyChunkError("expected TEAM/ROBOT, e.g. blue/1")
            robots.append(f"{keys.team_chunk(team)}/{keys.robot_chunk(robot)}")
        except keys.KeyChunkError as exc:
            raise argparse.ArgumentTypeError(f"{item!r}: {exc}") from None
    return robots


def _positive_seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not value > 0 or math.isinf(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive number of seconds")
    return value


def _tcp_address(endpoint: str) -> tuple[str, int] | None:
    """The host and port of a ``tcp/<host>:<port>`` endpoint; None for another protocol."""
    protocol, _, rest = endpoint.partition("/")
    host, _, port = rest.split("?")[0].split("#")[0].rpartition(":")
    if protocol != "tcp" or not port.isdigit():
        return None
    return host.strip("[]"), int(port)


def _unreachable(endpoints: Sequence[str]) -> list[str]:
    """Why each ``tcp/`` endpoint refuses a TCP connection (``endpoint: reason``), if all of them do."""
    reasons = []
    for endpoint in endpoints:
        address = _tcp_address(endpoint)
        if address is None:
            return []  # another protocol: the session will tell
        try:
            socket.create_connection(address, timeout=PROBE_TIMEOUT_S).close()
            return []
        except OSError as exc:
            reasons.append(f"{endpoint}: {exc.strerror or 'timed out'}")
    return reasons


def _source(heartbeat_key: str) -> str:
    """The host a heartbeat comes from: ``blue/1`` for a role's, ``sim`` for the bridge's."""
    parts = heartbeat_key.split("/")
    return "sim" if heartbeat_key == keys.SIM_HEARTBEAT else f"{parts[1]}/{parts[2]}"


def _robot_order(name: str) -> tuple[str, int]:
    team, _, robot = name.partition("/")
    return team, int(robot) if robot.isdigit() else -1


def _listen(session, listen_s: float, findings: Findings) -> None:
    """The tokens live at the end of ``listen_s``, and each sender's clock offset over the
    heartbeats heard meanwhile."""
    inbox: queue.SimpleQueue = queue.SimpleQueue()

    def hand_off(sample) -> None:
        inbox.put((time.time_ns(), sample))  # the arrival time belongs to the sample

    subscribers = [session.declare_subscriber(key, hand_off) for key in (keys.HEARTBEATS, keys.SIM_HEARTBEAT)]
    # A subscriber with history, not one query: a query made as the session opens can miss
    # tokens that reach this session a moment later (seen behind a second manager's hub).
    subscribers.append(session.liveliness().declare_subscriber(keys.LIVELINESS, hand_off, history=True))
    tokens: set[str] = set()
    decoder = Decoder()
    deadline = time.monotonic() + listen_s
    while (left := deadline - time.monotonic()) > 0:
        try:
            arrived_ns, sample = inbox.get(timeout=left)
        except queue.Empty:
            break
        key = str(sample.key_expr)
        if key.startswith(_TOKENS):
            (tokens.add if sample.kind == zenoh.SampleKind.PUT else tokens.discard)(key)
            continue
        beat = decoder.decode(key, sample.payload.to_bytes(), Heartbeat, str(sample.encoding))
        if beat is None or beat.stamp_ns <= 0:
            continue
        # stamp - arrival is the sender's clock offset less the message's delay; the largest
        # over many messages is the offset with the least delay in it
        offset_s = (beat.stamp_ns - arrived_ns) / 1e9
        source = _source(key)
        findings.offsets_s[source] = max(findings.offsets_s.get(source, -math.inf), offset_s)
    for subscriber in subscribers:
        subscriber.undeclare()
    for key in tokens:
        chunks = key.removeprefix(_TOKENS).split("/")
        if len(chunks) == 3:
            findings.robots.setdefault(f"{chunks[0]}/{chunks[1]}", set()).add(chunks[2])
        else:
            findings.others.add("/".join(chunks))


def _statuses(session) -> list[Status]:
    """Every manager's status, the latest of each. Consolidation off: a manager may answer on the
    query's own key expression (``cross/manager/*/status``), and zenoh's default would then keep
    one answer of them all."""
    decoder = Decoder()
    latest: dict[str, Status] = {}
    replies = session.get(keys.manager_status_key("*"), timeout=QUERY_TIMEOUT_S,
                          consolidation=zenoh.ConsolidationMode.NONE)
    for reply in replies:
        if reply.ok is None:
            continue
        sample = reply.ok
        status = decoder.decode(str(sample.key_expr), sample.payload.to_bytes(), Status, str(sample.encoding))
        if status is not None and (status.manager not in latest or status.stamp_ns > latest[status.manager].stamp_ns):
            latest[status.manager] = status
    return [latest[name] for name in sorted(latest)]


def judge(findings: Findings, expect: Sequence[str], max_skew_s: float) -> None:
    """Add to ``findings`` the problems in what was seen: an expected robot not live, a process
    that is not running, a clock too far from this host's, nothing live at all."""
    for robot in expect:
        if robot not in findings.robots:
            team, _, number = robot.partition("/")
            findings.problems.append(Problem(
                f"{robot} is not live (no role of it holds a liveliness token at the hub)",
                f"on {robot}, check that its stack runs (systemctl status cross-robot@{team}-{number}) "
                f"and that its link to the hub is up (ip link; ping the hub's address); a robot whose "
                f"link comes back rejoins within about a second"))
    for status in findings.statuses:
        for proc in status.processes:
            if proc.state not in _HEALTHY and not (proc.state == "exited" and proc.last_exit == 0):
                findings.problems.append(Problem(
                    f"manager {status.manager}: {proc.name} is {proc.state} "
                    f"(restarts {proc.restarts}, last exit {proc.last_exit})",
                    f"read {proc.name}.log in the manager's run folder (cross status --manager "
                    f"{status.manager}; on a robot, journalctl -u cross-robot@{status.manager})"))
    for source, offset_s in sorted(findings.offsets_s.items()):
        if abs(offset_s) > max_skew_s:
            findings.problems.append(Problem(
                f"the clock of {source} is {abs(offset_s):.2f} s {'ahead of' if offset_s > 0 else 'behind'} "
                f"this host's (limit {max_skew_s} s)",
                f"synchronise the clocks of {source} and of this host with the team's time server "
                f"(chrony or systemd-timesyncd against the base station)"))
    if not findings.robots and not findings.others:
        findings.problems.append(Problem(
            "nothing is live at the hub: no robot, simulator or manager",
            "start the stacks (systemctl start cross-robot@TEAM-N, cross-sim); a team's credential "
            "sees only its own team: look with the observer's (--zenoh-credentials .../observer.cred)"))


def examine(cfg: SessionConfig, expect: Sequence[str] = (), listen_s: float = LISTEN_S,
            max_skew_s: float = MAX_SKEW_S) -> Findings:
    """What the doctor finds on the hub of ``cfg``.

    Raises :class:`ConfigError` for settings that cannot be used at all (e.g. a credential file
    that is missing or open to others); a hub that cannot be reached or refuses is a problem.
    """
    zenoh_config(cfg)  # a bad credential file is the user's error, not the network's
    findings = Findings(hub=", ".join(cfg.connect))
    if reasons := _unreachable(cfg.connect):
        findings.problems.append(Problem(
            f"the hub is not reachable from this host ({'; '.join(reasons)})",
            "start the hub (on the simulator host: systemctl start cross-sim, or cross launch "
            "compose/sim_host.toml), check this host's link and address, and that the hub's port is open"))
        return findings
    try:
        with open_session(cfg) as session:
            findings.session_open = True
            _listen(session, listen_s, findings)
            findings.statuses = _statuses(session)
    except ConfigError:
        findings.problems.append(Problem(
            "the hub accepts connections but refused the session",
            "present a credential of this team network: --zenoh-credentials <credentials folder>/observer.cred "
            "(cross credentials make wrote it with the hub's users.txt)"))
        return findings
    judge(findings, expect, max_skew_s)
    return findings


def report(findings: Findings, out: IO[str] = sys.stdout) -> None:
    """What was found, one line per fact, then one line per problem and a summary line."""
    if findings.session_open:
        out.write(f"hub {findings.hub}: session open\n")
        for robot in sorted(findings.robots, key=_robot_order):
            out.write(f"live: {robot}: {' '.join(sorted(findings.robots[robot]))}\n")
        for other in sorted(findings.others):
            out.write(f"live: {other}\n")
        for status in findings.statuses:
            running = sum(proc.state == "running" for proc in status.processes)
            out.write(f"manager {status.manager}: {running} of {len(status.processes)} processes running\n")
        if findings.offsets_s:
            clocks = ", ".join(f"{source} {offset:+.3f} s" for source, offset in sorted(findings.offsets_s.items()))
            out.write(f"clocks against this host's: {clocks}\n")
        else:
            out.write("clocks: no heartbeat heard\n")
    for problem in findings.problems:
        out.write(problem.line() + "\n")
    count = len(findings.problems)
    out.write(f"{count} problem{'s' if count != 1 else ''}\n" if count else "no problems\n")


def run(args: argparse.Namespace, cfg: SessionConfig) -> int:
    """``cross doctor`` with the session settings ``cfg``: 1 if it found a problem, else 0."""
    findings = examine(cfg, args.expect, args.listen_s, args.max_skew_s)
    report(findings)
    return 1 if findings.problems else 0


def _one_line_error(message: str) -> NoReturn:
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(2)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The flags of ``cross doctor`` beside the session flags; its argument errors take one line."""
    parser.add_argument("--connect", dest="zenoh_connect", action="append", metavar="ENDPOINT",
                        help="the hub, repeatable (the same as --zenoh-connect; default tcp/127.0.0.1:7447)")
    parser.add_argument("--expect", type=parse_expect, default=[], metavar="TEAM/ROBOT,...",
                        help="robots that must be live, e.g. blue/1,blue/2")
    parser.add_argument("--listen-s", type=_positive_seconds, default=LISTEN_S,
                        help=f"how long to hear heartbeats for the clocks (default {LISTEN_S})")
    parser.add_argument("--max-skew-s", type=_positive_seconds, default=MAX_SKEW_S,
                        help=f"largest clock offset from this host's that is fine (default {MAX_SKEW_S})")
    parser.error = _one_line_error  # type: ignore[method-assign]
