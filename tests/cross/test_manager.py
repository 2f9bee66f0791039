"""The manager on real processes and a real hub: restarts, hangs, crash loops, shutdown."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import HERE, child_env, endpoint, free_port, wait_for
from cross import codec, keys
from cross.config import SessionConfig
from cross.messages import Pose, Status
from cross.session import open_session

DATA = HERE / "data"


class Launch:
    """``cross launch`` of a compose file on a fresh port, with a client session on its hub."""

    def __init__(self, compose: str, run_folder: Path, *extra: str):
        port = free_port()
        self.hub = endpoint(port)
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "cross.cli", "launch", str(DATA / compose),
             "--set", f'zenoh.listen=["{self.hub}"]', "--set", f'run.folder="{run_folder}"', *extra],
            env=child_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            start_new_session=True,
        )
        self._closing = contextlib.ExitStack()
        self.session = self._closing.enter_context(
            open_session(SessionConfig(mode="peer", listen=[], connect=[self.hub]))
        )
        self.decoder = codec.Decoder()

    def status(self) -> dict[str, object] | None:
        """The manager's processes by name, or None if it did not answer."""
        for reply in self.session.get(keys.manager_status_key("*"), timeout=1.0):
            if reply.ok is not None:
                msg = self.decoder.decode("status", reply.ok.payload.to_bytes(), Status)
                if msg is not None:
                    return {p.name: p for p in msg.processes}
        return None

    def until(self, predicate, timeout_s: float):
        """The status of the first answer that satisfies ``predicate`` within ``timeout_s``."""
        return wait_for(lambda: (s := self.status()) is not None and predicate(s) and s, timeout_s, 0.05)

    def stop(self) -> tuple[int, str, str]:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        out, err = self.proc.communicate(timeout=20)
        return self.proc.returncode, out, err

    def close(self) -> None:
        """Kill the manager's group if it still runs; close the client session."""
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
        self.proc.wait(10)
        self._closing.close()


@pytest.fixture
def launch(tmp_path):
    started: list[Launch] = []

    def start(compose: str, *extra: str) -> Launch:
        started.append(Launch(compose, tmp_path / "runs", *extra))
        return started[-1]

    yield start
    for item in started:
        item.close()


def _running(names):
    return lambda s: all(s[n].state == "running" for n in names)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is dead too
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.slow
def test_a_killed_role_is_back_within_2_s(launch):
    run = launch("echoes.toml")
    status = run.until(_running(["blue-1-echo", "blue-2-echo", "red-1-ticker"]), 30)
    assert status, "the roles never all ran"
    old = status["blue-1-echo"].pid
    os.kill(old, signal.SIGKILL)
    killed_at = time.monotonic()
    back = run.until(lambda s: s["blue-1-echo"].state == "running" and s["blue-1-echo"].pid != old, 5)
    recovery_s = time.monotonic() - killed_at
    assert back, "the killed role never came back"
    assert recovery_s < 2.0, f"back after {recovery_s:.2f} s"
    assert back["blue-1-echo"].restarts == 1 and back["blue-1-echo"].last_exit == -signal.SIGKILL
    assert back["blue-2-echo"].restarts == 0
    code, _, err = run.stop()
    assert code == 0, err


@pytest.mark.slow
def test_a_stopped_role_is_found_by_its_heartbeat_and_restarted_within_3_s(launch):
    run = launch("echoes.toml")
    status = run.until(_running(["blue-1-echo", "blue-2-echo"]), 30)
    assert status
    old = status["blue-2-echo"].pid
    os.kill(old, signal.SIGSTOP)
    stopped_at = time.monotonic()
    back = run.until(lambda s: s["blue-2-echo"].state == "running" and s["blue-2-echo"].pid != old, 6)
    recovery_s = time.monotonic() - stopped_at
    assert back, "the hung role was never restarted"
    assert recovery_s < 3.0, f"restarted after {recovery_s:.2f} s"
    assert not _alive(old), "the hung process was left behind"
    code, _, err = run.stop()
    assert code == 0
    assert "no heartbeat" in err


@pytest.mark.slow
def test_a_crash_loop_ends_fatal_while_the_others_keep_running(launch):
    run = launch("crashloop.toml")
    status = run.until(lambda s: s["crasher"].state == "fatal", 30)
    assert status, "the crash loop never went FATAL"
    assert status["crasher"].restarts == 3 and status["crasher"].last_exit == 3
    assert status["crasher"].pid is None
    echo = status["blue-1-echo"]
    assert echo.state == "running" and echo.restarts == 0
    # The healthy role still answers.
    got = []
    sub = run.session.declare_subscriber(keys.data_key("blue", 1, "echo", "pong"), lambda s: got.append(s))
    for tick in range(50):
        run.session.put(keys.data_key("blue", 1, "echo", "ping"), codec.encode(Pose(tick=tick, x_m=0.0, y_m=0.0, theta_rad=0.0)))
        if wait_for(lambda: got, 0.1):
            break
    assert got
    sub.undeclare()
    code, _, err = run.stop()
    assert code == 0 and "FATAL" in err


@pytest.mark.slow
def test_shutdown_stops_every_process_in_reverse_order_and_leaves_none_behind(launch, tmp_path):
    run = launch("echoes.toml")
    status = run.until(_running(["blue-1-echo", "blue-2-echo", "red-1-ticker"]), 30)
    assert status
    pids = [p.pid for p in status.values()]
    code, _, err = run.stop()
    assert code == 0
    assert not [pid for pid in pids if _alive(pid)]
    stops = [line.split()[3].rstrip(":") for line in err.splitlines() if "stopped, exit status 0" in line]
    assert stops == ["red-1-ticker", "blue-2-echo", "blue-1-echo"]
    folder = next((tmp_path / "runs").iterdir())
    assert {p.name for p in folder.iterdir()} >= {"manager.log", "compose.json", "blue-1-echo.log"}


@pytest.mark.slow
def test_a_killed_manager_leaves_no_orphan(launch):
    run = launch("echoes.toml")
    status = run.until(_running(["blue-1-echo", "blue-2-echo", "red-1-ticker"]), 30)
    assert status
    os.kill(run.proc.pid, signal.SIGKILL)
    pids = [p.pid for p in status.values()]
    assert wait_for(lambda: not any(_alive(pid) for pid in pids), 5), "children outlived their manager"


@pytest.mark.slow
def test_an_exit_with_process_ends_the_launch_and_its_stdout_is_forwarded(launch):
    run = launch("finite.toml")
    out, err = run.proc.communicate(timeout=60)
    code = run.proc.returncode
    assert code == 0, err
    assert out.strip() == "outcome: goal"
    assert "blue-1-echo: stopped" in err


@pytest.mark.slow
def test_single_process_runs_every_role_in_one_process_on_the_same_keys(launch):
    run = launch("echoes.toml", "--single-process")
    status = run.until(lambda s: s.get("roles") is not None and s["roles"].state == "running", 30)
    assert status and list(status) == ["roles"]
    got = []
    sub = run.session.declare_subscriber(keys.data_key("blue", 2, "echo", "pong"), lambda s: got.append(s))
    for tick in range(50):
        run.session.put(keys.data_key("blue", 2, "echo", "ping"), codec.encode(Pose(tick=tick, x_m=1.0, y_m=0.0, theta_rad=0.0)))
        if wait_for(lambda: got, 0.1):
            break
    assert got
    sub.undeclare()
    code, _, _ = run.stop()
    assert code == 0


def test_a_hub_port_in_use_is_one_line_and_exit_code_2(hub, tmp_path):
    taken, _ = hub
    done = subprocess.run(
        [sys.executable, "-m", "cross.cli", "launch", str(DATA / "echoes.toml"),
         "--set", f'zenoh.listen=["{taken}"]', "--set", f'run.folder="{tmp_path}/runs"'],
        env=child_env(), capture_output=True, text=True, timeout=60,
    )
    assert done.returncode == 2
    assert done.stderr.startswith("error: zenoh session") and done.stderr.count("\n") == 1
    assert not (tmp_path / "runs").exists()
