"""The bridge process over real zenoh sessions on a free loopback port, with this test as the roles."""

from __future__ import annotations

import json
import os
import queue
import signal
import subprocess
import sys
import time

import msgspec
import pytest
from sim_helpers import scenario_toml

from cross import keys
from cross.codec import Decoder, encode, encoding_of
from cross.config import SessionConfig, free_port
from cross.messages import Clock, Command, Referee
from cross.session import open_session
from sim_bridge.progress import PROGRESS_FILE, Progress
from sim_bridge.recording import read_recording, recording_path
from sim_bridge.scenario import parse_scenario
from sim_bridge.trial import Trial

ROBOTS = [("blue", 1, -2.0, 0.0, 0.0), ("red", 1, 2.0, 1.0, 3.14)]
WAIT_S = 20.0  # upper bound of every wait for the bridge (start-up included)


@pytest.fixture
def hub():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with open_session(SessionConfig(listen=[endpoint], connect=[])) as session:
        yield endpoint, session


@pytest.fixture
def bridge_process(tmp_path, hub):
    """Starts the bridge on a scenario file in its own process group; kills it at the end."""
    started = []

    def start(*flags: str, time_limit_s: float = 1.0) -> subprocess.Popen:
        path = tmp_path / "two.toml"
        path.write_text(scenario_toml(ROBOTS, (0.0, 0.0), time_limit_s=time_limit_s, perturbation=(0.1, 0.1, 0.1)))
        process = subprocess.Popen(
            [sys.executable, "-m", "sim_bridge.bridge", "--scenario", str(path), "--zenoh-connect", hub[0], *flags],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
        started.append(process)
        return process

    yield start
    for process in started:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
        process.communicate(timeout=10)


def listen(session, key: str, cls):
    """A subscriber on ``key`` and a function returning its next decoded message (or None after ``timeout_s``)."""
    inbox: queue.SimpleQueue = queue.SimpleQueue()
    subscriber = session.declare_subscriber(key, lambda sample: inbox.put(sample.payload.to_bytes()))
    decoder = Decoder()

    def next_message(timeout_s: float = WAIT_S):
        try:
            return decoder.decode(key, inbox.get(timeout=timeout_s), cls)
        except queue.Empty:
            return None

    return subscriber, next_message


def command(session, team: str, robot: int, tick: int, vx: float = 0.1) -> None:
    session.put(keys.data_key(team, robot, "control", "command"), encode(Command(tick=tick, vx_mps=vx)),
                encoding=encoding_of(Command))


def test_lockstep_waits_for_every_command_then_matches_the_in_process_trial(hub, bridge_process, tmp_path):
    endpoint, session = hub
    subscriber, next_clock = listen(session, keys.SIM_CLOCK, Clock)
    process = bridge_process("--seed", "4", "--trials", "1", "--tick-deadline-s", "60", "--startup-timeout-s", "60",
                             "--record-dir", str(tmp_path / "rec"), "--tag", "strategy=test")
    first = next_clock()
    assert first is not None and first.mode == "lockstep"
    # nobody answered: the bridge re-publishes the first tick but does not step
    ticks = set()
    deadline = time.monotonic() + 1.5
    while time.monotonic() < deadline:
        clock = next_clock(0.2)
        if clock is not None:
            ticks.add(clock.tick)
    assert ticks <= {first.tick}
    command(session, "blue", 1, first.tick)
    assert all(c is None or c.tick == first.tick for c in (next_clock(0.3) for _ in range(3)))
    command(session, "red", 1, first.tick)
    played = [first.tick]
    for _ in range(100):  # bounded: the trial lasts 20 ticks
        clock = next_clock()
        assert clock is not None
        if clock.tick == played[-1]:
            continue  # a re-publication of the start-up tick
        assert clock.tick == played[-1] + 1
        played.append(clock.tick)
        command(session, "blue", 1, clock.tick)
        command(session, "red", 1, clock.tick)
        if len(played) == 21:
            break
    out, err = process.communicate(timeout=WAIT_S)
    assert process.returncode == 0, err
    result = json.loads(out.strip())
    perception = result.pop("errors")
    assert result == {"scenario": "test", "seed": 4, "trial": 0, "outcome": "timeout", "t_outcome_s": 1.0,
                      "deadline_misses": 0, "strategy": "test"}
    # the attacker (blue/1) is this test, which publishes no pose, percepts or intent: nothing to audit
    assert perception["team"] == "blue" and perception["poses"] == perception["decisions"] == 0
    assert perception["loc_err_m"] is None and perception["robots"]["blue/1"]["poses"] == 0
    subscriber.undeclare()
    # the same commands in-process give the recorded trajectory bit for bit
    recorded = read_recording(recording_path(tmp_path / "rec", "test", 4, 0))
    scenario = parse_scenario(scenario_toml(ROBOTS, (0.0, 0.0), time_limit_s=1.0, perturbation=(0.1, 0.1, 0.1)), "t")
    with Trial(scenario, seed=4, trial=0) as trial:
        local = [trial.reset().truth]
        while trial.outcome is None:
            local.append(trial.step({"blue/1": Command(vx_mps=0.1), "red/1": Command(vx_mps=0.1)}, {}).truth)
    assert [t.robots for t in recorded.truths] == [t.robots for t in local]
    assert [t.ball for t in recorded.truths] == [t.ball for t in local]
    assert recorded.outcome is not None and recorded.outcome.outcome == "timeout"


def test_a_missing_robot_costs_one_deadline_per_tick_and_is_reported(hub, bridge_process):
    endpoint, session = hub
    subscriber, next_clock = listen(session, keys.SIM_CLOCK, Clock)
    process = bridge_process("--trials", "1", "--tick-deadline-s", "0.05", "--startup-timeout-s", "0.5",
                             "--absent", "red/1", time_limit_s=0.5)
    clock = next_clock()
    for _ in range(200):  # answer for blue/1 only: no robot is missing, no deadline passes
        if clock is None:
            break
        command(session, "blue", 1, clock.tick)
        clock = next_clock(2.0)
    out, err = process.communicate(timeout=WAIT_S)
    assert process.returncode == 0, err
    assert json.loads(out)["deadline_misses"] == 0, out
    # now nobody answers: every tick waits for the deadline
    process = bridge_process("--trials", "1", "--tick-deadline-s", "0.05", "--startup-timeout-s", "0.5", time_limit_s=0.5)
    out, err = process.communicate(timeout=WAIT_S)
    assert process.returncode == 0, err
    assert json.loads(out)["deadline_misses"] == 10, out
    assert "without the command of blue/1, red/1" in err
    subscriber.undeclare()


def test_sigterm_aborts_the_trial_and_exits_cleanly(hub, bridge_process):
    endpoint, session = hub
    subscriber, next_referee = listen(session, keys.SIM_REFEREE, Referee)
    process = bridge_process("--mode", "realtime", "--trials", "3", "--startup-timeout-s", "0.2", time_limit_s=60.0)
    referee = next_referee()
    assert referee is not None
    for _ in range(20):  # until the trial plays (after the start-up wait)
        if referee is None or referee.state == "playing":
            break
        referee = next_referee(2.0)
    assert referee is not None and referee.state == "playing"
    os.killpg(process.pid, signal.SIGTERM)
    out, err = process.communicate(timeout=WAIT_S)
    assert process.returncode == 0, err
    assert out == ""
    states = []
    for _ in range(200):
        referee = next_referee(1.0)
        if referee is None:
            break
        states.append(referee.outcome)
    assert "aborted" in states
    assert "Traceback" not in err
    subscriber.undeclare()


@pytest.mark.parametrize("flags, expected", [
    (["--scenario", "nowhere.toml"], "nowhere.toml: cannot read"),
    (["--scenario", "midfield", "--absent", "red/9"], "--absent red/9: no such robot in scenario midfield"),
    (["--scenario", "midfield", "--tag", "seed=3"], "--tag seed: would hide the result field"),
    (["--scenario", "midfield", "--tick-deadline-s", "0"], "--tick-deadline-s 0.0: Expected `float` > 0.0"),
    (["--scenario", "midfield", "--seed", "99999999999999999999999"], "--seed 99999999999999999999999: Expected `int` <="),
    ([], "--scenario: required"),
    (["--params-json", '{"scenario": "midfield", "seed": "one"}'], "--seed 'one': Expected `int`, got `str`"),
    (["--params-json", "[1]"], "--params-json: expected a JSON object"),
    (["--scenario", "midfield", "--units-json", '[{"role": "vision"}]'], "--units-json: Object missing required field `module`"),
    (["--scenario", "midfield", "--units-json", '[{"role": "x", "module": "nowhere", "team": "blue", "robot": 1}]'],
     "role x: cannot import 'nowhere'"),
])
def test_bad_flags_get_one_line_and_exit_2(flags, expected):
    process = subprocess.run([sys.executable, "-m", "sim_bridge.bridge", *flags], capture_output=True, text=True,
                             timeout=WAIT_S)
    assert process.returncode == 2
    errors = [line for line in process.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and expected in errors[0]
    assert "Traceback" not in process.stderr


def test_a_commands_kick_is_used_once_and_older_messages_do_not_replace_newer():
    from cross.messages import Head
    from sim_bridge.commands import Commands

    commands = Commands(["blue/1", "red/1"], tick=6)  # the simulator has published tick 6
    assert commands.missing(0) == ["blue/1", "red/1"]
    commands.put_command("blue/1", Command(tick=5, vx_mps=0.1, kick_speed_mps=2.0))
    commands.put_command("red/1", Command(tick=5))
    assert commands.missing(5) == [] and commands.missing(6) == ["blue/1", "red/1"]
    assert commands.take()["blue/1"].kick_speed_mps == 2.0
    reused = commands.take()["blue/1"]
    assert (reused.kick_speed_mps, reused.vx_mps) == (0.0, 0.1)
    commands.put_command("blue/1", Command(tick=4, vx_mps=-0.1))  # late and stale: ignored
    assert commands.take()["blue/1"].vx_mps == 0.1
    commands.put_head("blue/1", Head(tick=5, pan_rad=0.5))  # blue/1 steers its head: wait for it too
    commands.put_command("blue/1", Command(tick=6))
    commands.put_command("red/1", Command(tick=6))
    assert commands.missing(6) == ["blue/1"]


def test_a_command_or_head_for_a_tick_not_yet_published_is_refused_and_cannot_pin_a_robot():
    from cross.messages import Head
    from sim_bridge.commands import Commands

    commands = Commands(["blue/1"], tick=3)
    commands.put_command("blue/1", Command(tick=3, vx_mps=0.1))  # positive control: the current tick
    commands.put_command("blue/1", Command(tick=10**9, vx_mps=-0.2))  # forged: far in the future
    commands.put_head("blue/1", Head(tick=4, pan_rad=1.0))
    assert commands.refused == 2 and commands.latest["blue/1"].vx_mps == 0.1 and "blue/1" not in commands.heads
    commands.tick = 4
    commands.put_command("blue/1", Command(tick=4, vx_mps=0.3))  # the next real command still counts
    assert commands.take()["blue/1"].vx_mps == 0.3


def test_params_json_gives_the_settings_the_flags_win_and_other_keys_are_ignored():
    from sim_bridge.settings import build_parser, parse_options

    params = {"scenario": "wing", "seed": 3, "trials": 5, "mode": "realtime", "absent": ["red/1"],
              "tags": {"strategy": "qcbr"}, "team_robots": [1, 2], "strategy": "qcbr", "limbs": True}
    options = parse_options(build_parser().parse_args(["--params-json", json.dumps(params), "--seed", "9"]))
    given = options.settings
    assert (options.scenario.name, given.seed, given.trials, given.mode, given.limbs) == ("wing", 9, 5, "realtime", True)
    flagged = parse_options(build_parser().parse_args(["--params-json", json.dumps(params), "--no-limbs"])).settings
    assert flagged.limbs is False
    assert options.absent == {"red/1"} and given.tags == {"strategy": "qcbr"}
    defaults = parse_options(build_parser().parse_args(["--scenario", "midfield"])).settings
    assert (defaults.seed, defaults.trials, defaults.first_trial, defaults.mode, defaults.vision_noise,
            defaults.limbs) == (0, 1, 0, "lockstep", 1.0, False)
    assert (defaults.tick_deadline_s, defaults.startup_timeout_s, defaults.record_dir, defaults.tags) == (1.0, 60.0, None, {})


def test_realtime_plays_on_without_commands_at_the_clock_rate(hub, bridge_process):
    endpoint, session = hub
    subscriber, next_clock = listen(session, keys.SIM_CLOCK, Clock)
    process = bridge_process("--mode", "realtime", "--trials", "1", "--startup-timeout-s", "0.2", time_limit_s=0.5)
    out, err = process.communicate(timeout=WAIT_S)
    assert process.returncode == 0, err
    result = json.loads(out)
    assert (result["outcome"], result["t_outcome_s"], result["deadline_misses"]) == ("timeout", 0.5, 0)
    clocks = [c for c in iter(lambda: next_clock(1.0), None)][:100]
    assert {c.mode for c in clocks} == {"realtime"}
    assert [c.tick for c in clocks if c.tick > clocks[0].tick] == list(range(clocks[0].tick + 1, clocks[0].tick + 11))
    subscriber.undeclare()


def test_a_restarted_bridge_goes_on_from_the_trial_that_was_cut(hub, bridge_process, tmp_path, monkeypatch):
    endpoint, session = hub
    subscriber, next_clock = listen(session, keys.SIM_CLOCK, Clock)
    monkeypatch.setenv("CROSS_RUN_FOLDER", str(tmp_path))  # as under a manager
    progress = tmp_path / PROGRESS_FILE
    progress.write_bytes(msgspec.json.encode(Progress(next_trial=2, tick=500)))  # trials 0 and 1 done
    process = bridge_process("--mode", "realtime", "--trials", "3", "--startup-timeout-s", "0.2", time_limit_s=0.3)
    out, err = process.communicate(timeout=WAIT_S)
    assert process.returncode == 0, err
    assert [json.loads(line)["trial"] for line in out.splitlines()] == [2]
    first = next_clock(1.0)
    assert first is not None and first.trial == 2 and first.tick >= 500  # its ticks go on counting
    saved = msgspec.json.decode(progress.read_bytes(), type=Progress)
    assert saved.next_trial == 3 and saved.tick > 500
    process = bridge_process("--mode", "realtime", "--trials", "3", "--startup-timeout-s", "0.2", time_limit_s=0.3)
    out, err = process.communicate(timeout=WAIT_S)
    assert process.returncode == 0 and out == "", err  # every trial of the launch is done
    subscriber.undeclare()


def test_the_perception_setting_reaches_the_bridges_trials(hub, bridge_process):
    """blue/1 looks at the ball and the red robot; its kid-size camera over zenoh is the
    in-process kid-size trial's, and not the clean one's."""
    from cross.messages import Camera
    from sim_bridge.perception import CLEAN, resolve

    endpoint, session = hub
    subscriber, next_camera = listen(session, keys.sim_key("blue", 1, "camera"), Camera)
    process = bridge_process("--seed", "4", "--trials", "1", "--perception", "kidsize", "--tick-deadline-s", "60")
    heard: dict[int, list] = {}
    while len(heard) < 21:
        camera = next_camera()
        assert camera is not None
        if camera.tick not in heard:
            command(session, "blue", 1, camera.tick)
            command(session, "red", 1, camera.tick)
        heard[camera.tick] = camera.detections
    out, err = process.communicate(timeout=WAIT_S)
    assert process.returncode == 0, err
    subscriber.undeclare()
    scenario = parse_scenario(scenario_toml(ROBOTS, (0.0, 0.0), time_limit_s=1.0, perturbation=(0.1, 0.1, 0.1)), "t")

    def in_process(perception) -> dict[int, list]:
        with Trial(scenario, seed=4, trial=0, perception=perception) as trial:
            seen = {0: trial.reset().cameras["blue/1"].detections}
            while trial.outcome is None:
                obs = trial.step({"blue/1": Command(vx_mps=0.1), "red/1": Command(vx_mps=0.1)}, {})
                seen[obs.tick] = obs.cameras["blue/1"].detections
        return seen

    kidsize = in_process(resolve("kidsize"))
    assert heard == kidsize and heard[0] == []  # one tick of latency: nothing seen at the start
    assert kidsize != in_process(CLEAN)
