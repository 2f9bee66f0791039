"""``cross doctor`` on loopback: the live robots and roles of a real launch, a missing robot, a
process its manager gave up on, a sender's skewed clock, an unreachable hub, refused
credentials, and bad arguments (one ``error:`` line, exit 2)."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from pathlib import Path

from cross import keys, security
from cross.codec import encode, encoding_of
from cross.config import SessionConfig, free_port
from cross.messages import Heartbeat
from cross.session import open_session

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "cross"))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "security"))
from cross_harness import Launch, child_env, endpoint, wait_for  # noqa: E402
from security_harness import client_config, hub_config  # noqa: E402


def doctor(hub: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cross.cli", "doctor", "--connect", hub, *args],
                          capture_output=True, text=True, timeout=60, env=child_env())


def problems(done: subprocess.CompletedProcess) -> list[str]:
    return [line for line in done.stdout.splitlines() if line.startswith("problem: ")]


def test_doctor_lists_the_live_robots_and_roles_of_a_launch_then_names_a_missing_robot(tmp_path):
    launch = Launch("echoes.toml", tmp_path)
    try:
        names = ["blue-1-echo", "blue-2-echo", "red-1-ticker"]
        assert launch.until(lambda s: all(s[n].state == "running" for n in names), 60), "the launch never ran"
        done = doctor(launch.hub, "--expect", "blue/1,blue/2,red/1")
        lines = done.stdout.splitlines()
        assert done.returncode == 0, done.stdout + done.stderr
        assert {"live: blue/1: echo", "live: blue/2: echo", "live: red/1: ticker", "live: manager/echoes",
                "manager echoes: 3 of 3 processes running", "no problems"} <= set(lines), lines
        assert problems(done) == []

        done = doctor(launch.hub, "--expect", "blue/1,blue/3")
        assert done.returncode == 1
        assert "live: blue/1: echo" in done.stdout.splitlines()
        [missing] = problems(done)
        assert missing.startswith("problem: blue/3 is not live") and "; fix: " in missing
        assert "cross-robot@blue-3" in missing
    finally:
        launch.close()


def test_doctor_hears_every_manager_of_the_hub_and_flags_a_process_one_of_them_gave_up_on(tmp_path):
    first = Launch("echoes.toml", tmp_path / "first")
    # a second manager, linked to the first one's hub, whose crasher ends fatal
    second = Launch("crashloop.toml", tmp_path / "second", "--set", f'zenoh.connect=["{first.hub}"]',
                    "--set", "robots.blue.robots=[7]")
    try:
        def settled():
            done = doctor(first.hub, "--expect", "blue/1,blue/7")
            return done if "manager crashloop: 1 of 2 processes running" in done.stdout.splitlines() else None

        done = wait_for(settled, 60, 0.2)
        assert done is not None, "the second manager's crasher never ended fatal"
        lines = done.stdout.splitlines()
        assert done.returncode == 1
        assert {"live: blue/1: echo", "live: blue/7: echo", "manager echoes: 3 of 3 processes running",
                "manager crashloop: 1 of 2 processes running"} <= set(lines), done.stdout
        [fatal] = problems(done)
        assert fatal.startswith("problem: manager crashloop: crasher is fatal") and "crasher.log" in fatal
        # cross status hears both managers too (each answers on its own key)
        status = subprocess.run([sys.executable, "-m", "cross.cli", "status", "--json", "--zenoh-connect", first.hub],
                                capture_output=True, text=True, timeout=60)
        assert sorted(s["manager"] for s in json.loads(status.stdout)) == ["crashloop", "echoes"], status.stderr
    finally:
        second.close()
        first.close()


def _beat(session, team: str, robot: int, offset_s: float, stop: threading.Event) -> None:
    key = keys.heartbeat_key(team, robot, "ticker")
    while not stop.wait(0.05):
        beat = Heartbeat(stamp_ns=time.time_ns() + int(offset_s * 1e9), role="ticker", pid=1)
        session.put(key, encode(beat), encoding=encoding_of(Heartbeat))


def test_doctor_flags_a_clock_ahead_and_one_behind_and_not_a_clock_in_step():
    port = free_port()
    hub_cfg = SessionConfig(mode="router", listen=[endpoint(port)], connect=[])
    stop = threading.Event()
    with open_session(hub_cfg), open_session(SessionConfig(mode="client", listen=[], connect=[endpoint(port)])) as s:
        tokens = [s.liveliness().declare_token(keys.liveliness_key("blue", r, "ticker")) for r in (1, 8, 9)]
        beats = [threading.Thread(target=_beat, args=(s, "blue", r, off, stop), daemon=True)
                 for r, off in ((1, 0.0), (8, -2.0), (9, 2.0))]
        for thread in beats:
            thread.start()
        try:
            done = doctor(endpoint(port), "--expect", "blue/1,blue/8,blue/9")
        finally:
            stop.set()
            for thread in beats:
                thread.join(5)
            for token in tokens:
                token.undeclare()
    assert done.returncode == 1
    [clocks] = [line for line in done.stdout.splitlines() if line.startswith("clocks against this host's: ")]
    offsets = dict(item.rsplit(" ", 2)[:2] for item in clocks.partition(": ")[2].split(", "))
    assert abs(float(offsets["blue/1"])) < 0.25, clocks
    assert abs(float(offsets["blue/8"]) + 2.0) < 0.25 and abs(float(offsets["blue/9"]) - 2.0) < 0.25, clocks
    assert len(problems(done)) == 2, done.stdout
    behind, ahead = problems(done)
    assert behind.startswith("problem: the clock of blue/8 is 2.0") and " behind this host's" in behind
    assert ahead.startswith("problem: the clock of blue/9 is 2.0") and " ahead of this host's" in ahead
    assert "synchronise the clocks" in ahead


def test_doctor_says_an_unreachable_hub_is_unreachable_and_exits_1():
    port = free_port()
    with open_session(SessionConfig(mode="router", listen=[endpoint(port)], connect=[])):
        reached = doctor(endpoint(port))
    assert reached.stdout.startswith(f"hub {endpoint(port)}: session open\n")  # a hub there is reached
    done = doctor(endpoint(port))
    assert done.returncode == 1
    [unreachable] = problems(done)
    assert unreachable.startswith("problem: the hub is not reachable from this host") and "Connection refused" in unreachable
    assert "Traceback" not in done.stderr


def test_doctor_is_let_in_with_the_observers_credential_and_refused_with_a_wrong_one(tmp_path):
    creds = tmp_path / "creds"
    security.make_credentials(creds, ["blue"])
    wrong = tmp_path / "wrong.cred"
    wrong.write_text("observer:not-the-password\n")
    wrong.chmod(0o600)
    port = free_port()
    with open_session(hub_config(port, creds)), open_session(client_config(port, creds / "blue.cred")) as blue:
        token = blue.liveliness().declare_token(keys.liveliness_key("blue", 1, "vision"))
        hub = endpoint(port)
        seen = doctor(hub, "--zenoh-credentials", str(creds / "observer.cred"), "--expect", "blue/1")
        refused = doctor(hub, "--zenoh-credentials", str(wrong), "--expect", "blue/1")
        token.undeclare()
    assert seen.returncode == 0, seen.stdout + seen.stderr
    assert "live: blue/1: vision" in seen.stdout.splitlines()
    assert refused.returncode == 1
    [problem] = problems(refused)
    assert problem.startswith("problem: the hub accepts connections but refused the session")
    assert "observer.cred" in problem


def test_bad_values_get_one_error_line_and_exit_2(tmp_path):
    open_file = tmp_path / "open.cred"
    open_file.write_text("observer:x\n")
    open_file.chmod(0o644)
    hub = endpoint(free_port())
    assert doctor(hub, "--expect", "blue/1", "--listen-s", "0.5").returncode == 1  # good values: no hub there
    for args, says in ((["--expect", "blue"], "'blue': expected TEAM/ROBOT"),
                       (["--expect", "blue/x"], "not a robot number"),
                       (["--expect", "sim/1"], "reserved"),
                       (["--listen-s", "0"], "not a positive number"),
                       (["--max-skew-s", "nan"], "not a positive number"),
                       (["--zenoh-credentials", str(tmp_path / "none.cred")], "no such credential file"),
                       (["--zenoh-credentials", str(open_file)], "readable by others")):
        done = doctor(hub, *args)
        assert done.returncode == 2, (args, done.stdout, done.stderr)
        assert done.stdout == "" and done.stderr.count("\n") == 1 and done.stderr.startswith("error: "), (args, done.stderr)
        assert says in done.stderr, (args, done.stderr)
