"""A real small experiment on the full stack: the runner killed with SIGKILL mid-way, rerun, and
every trial in the log exactly once, with its retrievals; the report and the replay picture."""

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from experiment.results import TrialLog, trial_key
from sim_bridge.constants import CAMERA_RANGE_M

MATCH = Path(__file__).parents[2] / "compose" / "match.toml"


def experiment(out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "experiment", "--compose", str(MATCH), "--out", str(out),
         "--scenarios", "midfield", "--strategies", "qcbr,metric", "--trials", "2", "--single-process", "--jobs", "1",
         *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def until_first_trial(runner: subprocess.Popen, log: Path, timeout_s: float = 400) -> None:
    """Wait until ``log`` holds a finished trial, ``runner`` ended, or ``timeout_s`` passed."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and runner.poll() is None:
        if log.exists() and log.read_bytes().count(b"\n") >= 1:
            return
        time.sleep(0.2)


def processes_naming(text: str) -> list[int]:
    """Pids of live processes whose command line mentions ``text`` (this test's own folder)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                cmdline = (entry / "cmdline").read_bytes().decode(errors="replace")
                state = (entry / "stat").read_text().split()[2]
            except OSError:
                continue
            if text in cmdline and state != "Z":
                found.append(int(entry.name))
    return found


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_killed_experiment_resumes_without_losing_or_repeating_a_trial(tmp_path):
    out = tmp_path / "out"
    first = experiment(out, "--no-plots")
    log = out / "trials.jsonl"
    until_first_trial(first, log)
    assert first.poll() is None, first.stderr.read()
    first.send_signal(signal.SIGKILL)
    first.communicate(timeout=30)
    kept = log.read_bytes()
    assert 1 <= kept.count(b"\n") < 4

    # The launch knows the runner was its parent and stops by itself.
    for _ in range(100):
        if not processes_naming(str(out)):
            break
        time.sleep(0.2)
    assert not processes_naming(str(out))

    second = experiment(out)
    stdout, stderr = second.communicate(timeout=800)
    assert second.returncode == 0, stderr
    assert log.read_bytes().startswith(kept)  # nothing written before was touched
    records = list(TrialLog(out))
    keys = [trial_key(r) for r in records]
    assert len(keys) == len(set(keys)) == 4 == log.read_bytes().count(b"\n")
    assert {(r.strategy, r.trial) for r in records} == {(s, t) for s in ("qcbr", "metric") for t in (0, 1)}
    assert all(r.single_process and r.seed == 1 and r.outcome in ("goal", "out", "blocked", "timeout")
               for r in records)
    # Each trial's coordinator retrieves when a play starts (timed inside the decision process),
    # and adopts the play it retrieves.
    for r in records:
        assert len(r.retrievals) >= 1 and r.retrievals[0].adopted
        assert all(x.time_us > 0 and 0 < x.cpu_us and x.case for x in r.retrievals)

    report = json.loads((out / "report.json").read_text())
    rows = {row["strategy"]: row for row in report["rows"]}
    assert rows.keys() == {"qcbr", "metric"}
    for row in rows.values():
        assert row["trials"] == 2 and row["single_process"] is True
        assert 0.0 <= row["ci95"][0] <= row["ci95"][1] <= 1.0 and row["retrieval_us_median"] > 0
    assert "midfield@noise=1,cases=56" in report["speed_ratio"]
    assert report["run"]["plan"]["trials"] == 2 and report["run"]["plan"]["single_process"] is True
    assert report["run"]["layout"] == "single-process" and "Seed 1, single-process, " in (out / "report.md").read_text()
    throughput = report["run"]["throughput"]  # this run's own trials: the ones the kill left
    assert throughput["trials"] == 4 - kept.count(b"\n") and throughput["trials_per_hour"] > 0
    assert throughput["cpu_s_per_sim_s"] > 0 and throughput["cpu_source"] == "getrusage(RUSAGE_CHILDREN)"
    assert "trials/hour" in stdout
    assert "| midfield | qcbr | 1 | 56 | single | 2 |" in (out / "report.md").read_text()
    assert "Results per scenario and strategy" in stdout
    assert (out / "replay-midfield-s1-t0.png").stat().st_size > 0
    # the first cell's launch recorded its first trial, and none of the others it played
    assert [p.name for p in (out / "recordings").iterdir()] == ["truth-midfield-s1-t0.jsonl"]
    assert (out / "goal_rates.png").stat().st_size > 0


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_ctrl_c_stops_the_launch_keeps_the_trials_and_reports_them(tmp_path):
    out = tmp_path / "out"
    runner = experiment(out, "--no-plots", "--trials", "3")
    log = out / "trials.jsonl"
    until_first_trial(runner, log)
    runner.send_signal(signal.SIGINT)
    stdout, stderr = runner.communicate(timeout=120)
    assert runner.returncode == 130, stderr
    kept = list(TrialLog(out))
    assert 1 <= len(kept) < 6
    report = json.loads((out / "report.json").read_text())
    assert sum(row["trials"] for row in report["rows"]) == len(kept)
    assert "Results per scenario and strategy" in stdout
    assert not processes_naming(str(out))  # the launch was stopped, not left running


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_launches_run_at_once_each_heard_apart_give_the_trials_of_one_at_a_time(tmp_path):
    played = {}
    for jobs in ("1", "2"):
        out = tmp_path / f"jobs-{jobs}"
        runner = subprocess.Popen(
            [sys.executable, "-m", "experiment", "--compose", str(MATCH), "--out", str(out),
             "--scenarios", "midfield", "--strategies", "qcbr,metric", "--trials", "1", "--single-process",
             "--no-plots", "--jobs", jobs], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        _, stderr = runner.communicate(timeout=500)
        assert runner.returncode == 0, stderr
        # Lockstep: outcome, time and every retrieved case are the same however launches overlap;
        # a launch hearing the other's retrievals would not give the same cases.
        played[jobs] = sorted((r.strategy, r.trial, r.outcome, r.t_outcome_s, [x.case for x in r.retrievals])
                              for r in TrialLog(out))
        assert [p[0] for p in played[jobs]] == ["metric", "qcbr"] and all(p[4] for p in played[jobs])
    assert played["1"] == played["2"]
    # The runner checked every cell's parameters before the grid: no manager checks them again.
    managers = [log.read_text() for log in (tmp_path / "jobs-2" / "runs").glob("*/manager.log")]
    assert len(managers) == 2 and all("parameters checked by the caller" in text for text in managers)
    assert json.loads((tmp_path / "jobs-2" / "report.json").read_text())["run"]["plan"]["jobs"] == 2


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_capture_writes_the_scene_of_each_decision_as_a_situation_both_case_bases_load(tmp_path):
    from processes.strategies.playbook import casebase, load_situations

    plays = tmp_path / "captured.toml"
    done = subprocess.run(
        [sys.executable, "-m", "experiment", "--compose", str(MATCH), "--out", str(tmp_path / "out"),
         "--scenarios", "midfield", "--strategies", "qcbr", "--trials", "2", "--single-process", "--no-plots",
         "--capture", str(plays)], capture_output=True, text=True, timeout=500)
    assert done.returncode == 0, done.stderr
    records = list(TrialLog(tmp_path / "out"))
    adopted = [x for r in records for x in r.retrievals if x.adopted and x.case != "reactive"]
    captured = load_situations(plays)
    assert adopted and len(captured) == len(adopted)
    for s, x in zip(captured, adopted):
        assert x.case.split("/")[0].removesuffix("~mirror") in s.id and s.id.startswith("captured-midfield-s1-t")
        # the decider knew the ball: it or its teammate (over the team channel) had it within sight
        assert min(math.dist(p[:2], s.ball) for p in [s.coordinator, *s.teammates]) <= CAMERA_RANGE_M["ball"]
        assert len(s.teammates) == 1 and len(s.opponents) == 2
    assert len(casebase(plays)) == 8 * len(captured)  # every subset of the two opponents, and the mirror


def test_capture_refuses_a_test_scene_before_anything_runs(tmp_path):
    done = subprocess.run([sys.executable, "-m", "experiment", "--compose", str(MATCH), "--out",
                           str(tmp_path / "out"), "--scenarios", "own-half", "--capture", str(tmp_path / "c.toml")],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "own-half is a test scene" in done.stderr
    assert not (tmp_path / "out").exists() and not (tmp_path / "c.toml").exists()
