"""The manager on real processes and a real hub: restarts, hangs, crash loops, shutdown."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from cross import codec, compose, compose_processes, keys
from cross.config import SessionConfig, free_port
from cross.messages import Pose
from cross.session import open_session
from cross_harness import DATA, all_running, child_env, endpoint, wait_for
from cross_harness import alive as token_alive
from process_tools import alive


@pytest.mark.slow
def test_a_killed_role_is_back_within_2_s(launch):
    run = launch("echoes.toml")
    status = run.until(all_running(["blue-1-echo", "blue-2-echo", "red-1-ticker"]), 30)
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
    status = run.until(all_running(["blue-1-echo", "blue-2-echo"]), 30)
    assert status
    old = status["blue-2-echo"].pid
    os.kill(old, signal.SIGSTOP)
    stopped_at = time.monotonic()
    back = run.until(lambda s: s["blue-2-echo"].state == "running" and s["blue-2-echo"].pid != old, 6)
    recovery_s = time.monotonic() - stopped_at
    assert back, "the hung role was never restarted"
    assert recovery_s < 3.0, f"restarted after {recovery_s:.2f} s"
    assert not alive(old), "the hung process was left behind"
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
    status = run.until(all_running(["blue-1-echo", "blue-2-echo", "red-1-ticker"]), 30)
    assert status
    pids = [p.pid for p in status.values()]
    code, _, err = run.stop()
    assert code == 0
    assert not [pid for pid in pids if alive(pid)]
    stops = [line.split()[3].rstrip(":") for line in err.splitlines() if "stopped, exit status 0" in line]
    assert stops == ["red-1-ticker", "blue-2-echo", "blue-1-echo"]
    folder = next((tmp_path / "runs").iterdir())
    assert {p.name for p in folder.iterdir()} >= {"manager.log", "compose.json", "blue-1-echo.log"}


@pytest.mark.slow
def test_a_killed_manager_leaves_no_orphan(launch):
    run = launch("echoes.toml")
    status = run.until(all_running(["blue-1-echo", "blue-2-echo", "red-1-ticker"]), 30)
    assert status
    os.kill(run.proc.pid, signal.SIGKILL)
    pids = [p.pid for p in status.values()]
    assert wait_for(lambda: not any(alive(pid) for pid in pids), 5), "children outlived their manager"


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


def _zenoh_threads(pid: int) -> set[str]:
    """The names of a process's zenoh runtime threads (app-0, rx-1, net-0 ...)."""
    names = set()
    for task in os.listdir(f"/proc/{pid}/task"):
        with open(f"/proc/{pid}/task/{task}/comm") as f:
            names.add(f.read().strip())
    return {name for name in names if name.split("-")[0] in ("app", "acc", "tx", "rx", "net")}


@pytest.mark.slow
@pytest.mark.parametrize("extra, runtimes", [
    ((), {"app"}),  # the compact runtime: every zenoh task on the app runtime's one worker
    (("--set", "zenoh.node_runtime=zenoh"), {"app", "acc", "net", "rx", "tx"}),  # zenoh's defaults
])
def test_children_run_zenoh_on_the_runtime_the_compose_file_chooses(launch, extra, runtimes):
    run = launch("echoes.toml", *extra)
    status = run.until(all_running(["blue-1-echo", "blue-2-echo", "red-1-ticker"]), 30)
    assert status, "the roles never all ran"
    threads = _zenoh_threads(status["blue-1-echo"].pid)
    assert {name.split("-")[0] for name in threads} == runtimes, threads
    code, _, err = run.stop()
    assert code == 0, err


@pytest.mark.slow
def test_a_fatal_role_ends_a_finite_launch_with_one_line_naming_it(launch):
    run = launch("fatal_role.toml")
    started = time.monotonic()
    out, err = run.proc.communicate(timeout=60)
    assert time.monotonic() - started < 30, "the launch waited for its trials without the role"
    assert run.proc.returncode == 1, err
    errors = [line for line in err.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and errors[0].startswith("error: blue-1-crasher is FATAL"), err
    assert "last exit status 3" in errors[0]
    assert "trials: stopped" in err  # the others were stopped, not left behind
    assert "outcome" not in out


def test_only_a_finite_launch_ends_on_a_fatal_process_it_needs(tmp_path):
    loaded = compose.load(DATA / "fatal_role.toml")
    assert compose_processes.finite(loaded) and all(spec.needed for spec in compose_processes.processes(loaded))
    assert not compose_processes.finite(compose.load(DATA / "fatal_role.toml", ["trials=0"]))
    assert not compose_processes.finite(compose.load(DATA / "crashloop.toml"))
    spared = compose.load(DATA / "fatal_role.toml", ["process.trials.needed=false"])
    assert [spec.needed for spec in compose_processes.processes(spared)] == [False, True]


ONE_ROBOT = DATA.parents[1] / "security" / "data" / "one_robot.toml"


@pytest.mark.slow
@pytest.mark.timeout(240)
@pytest.mark.parametrize("how, says", [
    # a manager that joins the hub as a client (its children would join it too)
    (lambda hub: ["--set", "zenoh.mode=client", "--set", f'zenoh.connect=["{hub}"]'], "a manager named 'secure' already runs at"),
    # a manager of another name, a hub of its own, linked to the first: it would run the same bridge
    (lambda hub: ["--set", f'zenoh.listen=["tcp/127.0.0.1:{free_port()}"]', "--set", f'zenoh.connect=["{hub}"]',
                  "--set", "run.name=second"], "another launch (manager secure) already runs @cross/lv/"),
])
def test_a_second_manager_on_a_hub_refuses_to_start_and_the_first_plays_on(tmp_path, how, says):
    hub = endpoint(free_port())
    first = subprocess.Popen(
        [sys.executable, "-m", "cross.cli", "launch", str(ONE_ROBOT), "--json", "--set", "trials=8",
         "--set", f'zenoh.listen=["{hub}"]', "--set", f'run.folder="{tmp_path / "first"}"'],
        env=child_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        with open_session(SessionConfig(mode="peer", listen=[], connect=[hub])) as session:
            assert wait_for(lambda: token_alive(session, keys.SIM_LIVELINESS), 60), "the first launch never ran"
        second = subprocess.run(
            [sys.executable, "-m", "cross.cli", "launch", str(ONE_ROBOT), "--json", *how(hub),
             "--set", f'run.folder="{tmp_path / "second"}"'],
            env=child_env(), capture_output=True, text=True, timeout=60)
        out, err = first.communicate(timeout=120)
    finally:
        if first.poll() is None:
            os.killpg(first.pid, signal.SIGKILL)
            first.wait(10)
    assert second.returncode == 2, second.stderr
    assert second.stderr.count("\n") == 1 and second.stderr.startswith("error: ") and says in second.stderr, second.stderr
    assert not (tmp_path / "second").exists(), "the refused launch wrote a run folder"
    # The positive control: the first launch was there all along and played every trial.
    assert first.returncode == 0, err[-2000:]
    assert [json.loads(line)["trial"] for line in out.splitlines() if line.startswith("{")] == list(range(8))
