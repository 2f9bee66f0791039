"""``cross experiment`` refuses bad options with one line and exit code 2, before launching."""

import argparse
import os
import subprocess
import sys
from pathlib import Path

import pytest

from experiment import cli

MATCH = Path(__file__).parents[2] / "compose" / "match.toml"


def run(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "experiment", *args], capture_output=True,
                          text=True, timeout=60, cwd=cwd)


@pytest.mark.parametrize("args, says", [
    (["--strategies", "qcbr,random"], "--strategies: unknown random"),
    (["--strategies", "qcbr:frame=sideways"], "--strategies qcbr:frame=sideways: strategy 'qcbr' parameters: Invalid enum value 'sideways'"),
    (["--strategies", "metric:frame"], "--strategies: 'metric:frame': expected NAME:KEY=VALUE"),
    (["--scenarios", "nowhere"], "nowhere"),
    (["--vision-noise", "-1"], "--vision-noise: expected numbers >= 0"),
    (["--perception", "clean,bogus"], "--perception 'bogus': unknown profile (known: clean, harsh, kidsize)"),
    (["--compose", "missing.toml"], "--compose missing.toml: no such file"),
    (["--learn", "10", "--strategies", "reactive"], "--learn: reactive has no case base to learn"),
    (["--learn", "10", "--scenarios", "midfield,own-half"], "--learn: own-half is a test scene"),
    (["--learn", "10", "--seed", "7"], "--learn-seed 7: the training seed must differ from --seed"),
    (["--learn", "10", "--perception", "clean,kidsize"], "--learn: give one --perception"),
    (["--learn", "10", "--learn-eval-every", "-5"], "--learn-eval-every: expected a whole number >= 0"),
    (["--learn", "10", "--strategies", "qcbr:learning.policy.forget_below=2"], "policy.forget_below 2: Expected `float` <= 1.0"),
    (["--strategies", "qcbr:learning.policy.min_uses=3"], "learning.* needs learning.folder=DIR"),
    (["--learn", "10", "--strategies", "qcbr:learning.policy.shot_weight=-1"], "policy.shot_weight -1: Expected `float` >= 0.0"),
])
def test_a_bad_value_is_one_line_and_exit_2(tmp_path, args, says):
    done = run("--compose", str(MATCH), "--out", str(tmp_path / "out"), *args)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and says in lines[0]
    assert not (tmp_path / "out").exists()  # nothing ran, nothing written


@pytest.mark.parametrize("args", [["--trials", "0"], ["--vision-noise", "a,b"], ["--jobs", "0"], ["--frobnicate"]])
def test_a_malformed_option_exits_2_naming_it(tmp_path, args):
    done = run("--compose", str(MATCH), "--out", str(tmp_path), *args)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines()[-1].startswith("python -m experiment: error: ")


def test_a_bad_compose_file_is_named(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[run]\nname = 3\n")
    done = run("--compose", str(bad), "--out", str(tmp_path / "out"))
    assert done.returncode == 2
    assert done.stderr.startswith(f"error: {bad}") and len(done.stderr.strip().splitlines()) == 1


def test_a_compose_file_without_the_bridge_or_blue_is_refused(tmp_path):
    other = tmp_path / "other.toml"
    other.write_text('[[process]]\nname = "simulator"\nmodule = "sim_bridge.bridge"\nforward_stdout = true\nheartbeat = false\n')
    done = run("--compose", str(other), "--out", str(tmp_path / "out"))
    assert done.returncode == 2
    assert done.stderr.strip() == (f"error: --compose {other}: expected a [[process]] named 'sim' with "
                                   "forward_stdout = true (the bridge) and a [[robots]] team 'blue'")


def test_register_adds_the_same_command_to_cross():
    top = argparse.ArgumentParser(prog="cross")
    cli.register(top.add_subparsers(dest="command"))
    args = top.parse_args(["experiment", "--trials", "3", "--strategies", "qcbr,metric",
                           "--vision-noise", "0.5,1,2", "--single-process", "--jobs", "2"])
    assert args.run is cli.run
    assert (args.trials, args.strategies, args.vision_noise, args.single_process) == (3, ["qcbr", "metric"], [0.5, 1.0, 2.0], True)
    assert cli.plan_of(args).jobs == 2


def test_jobs_default_to_the_cores_for_single_process_launches_and_to_one_otherwise(tmp_path):
    top = argparse.ArgumentParser(prog="cross")
    cli.register(top.add_subparsers(dest="command"))
    common = ["experiment", "--out", str(tmp_path / "out"), "--compose", str(MATCH)]
    assert cli.plan_of(top.parse_args([*common, "--single-process"])).jobs == (os.cpu_count() or 1)
    assert cli.plan_of(top.parse_args(common)).jobs == 1
    assert cli.plan_of(top.parse_args([*common, "--single-process", "--jobs", "1"])).jobs == 1


def test_the_installed_cross_command_finds_experiment_through_its_entry_point():
    done = subprocess.run([sys.executable, "-m", "cross.cli", "experiment", "--help"], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0 and "--single-process" in done.stdout, done.stderr


def test_python_m_experiment_bench_is_the_match_bench():
    done = run("bench", "--help")
    assert done.returncode == 0 and "python -m experiment bench" in done.stdout, done.stderr


def test_registering_imports_neither_the_simulator_nor_the_runtime():
    # Every `cross` command loads the registered subcommands: this one must stay light.
    probe = ("import sys, argparse, experiment.cli as c; "
             "c.register(argparse.ArgumentParser().add_subparsers()); "
             "print(sorted(m for m in ('pybullet', 'zenoh', 'numpy', 'processes', 'matplotlib') if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60)
    assert done.stdout.strip() == "[]", done.stderr


def test_the_default_scenes_are_every_packaged_one_training_first():
    from experiment.cli import SCENARIOS
    from sim_bridge.scenario import load_scenario, packaged_scenarios

    assert sorted(SCENARIOS) == packaged_scenarios()
    groups = [load_scenario(name).group for name in SCENARIOS]
    assert groups == sorted(groups, key=lambda g: g != "training")


@pytest.fixture
def full_disk(tmp_path):
    """A 24 kB file system that the experiment fills (root only; elsewhere the test skips)."""
    mount = tmp_path / "full"
    mount.mkdir()
    made = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=24k", "tmpfs", str(mount)], capture_output=True)
    if made.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here: {made.stderr.decode().strip()}")
    yield mount
    subprocess.run(["umount", str(mount)], check=True)


def test_a_full_disk_ends_the_run_with_one_line_and_keeps_what_was_written(full_disk, tmp_path):
    out = full_disk / "out"
    # The scenario's recording is there already, so the launch records nothing (a recording
    # alone would fill the disk before any trial): it fills up with the launch's logs and the
    # trial log.
    (out / "recordings").mkdir(parents=True)
    (out / "recordings" / "truth-midfield-s1-t0.jsonl").write_text("")
    done = run("--trials", "3", "--scenarios", "midfield", "--strategies", "reactive", "--single-process",
               "--no-plots", "--out", str(out))
    assert done.returncode == 1, done.stderr
    errors = [line for line in done.stderr.splitlines() if line.startswith("error:")]
    # the launch that could not write its logs may say so first; the run ends on the reason
    assert errors[-1] == (f"error: {out}: No space left on device; the trials written so far are kept: make room "
                          "and run the same command again to go on")
    assert "Traceback" not in done.stderr
    assert (out / "trials.jsonl").exists()  # the log is there, whole lines only, for a rerun to go on
    assert all(line.endswith("\n") for line in (out / "trials.jsonl").read_text().splitlines(keepends=True))


def test_the_report_names_the_layout_the_launches_ran_the_roles_in(tmp_path):
    from experiment.run import Plan

    per_robot = tmp_path / "per_robot.toml"
    per_robot.write_text(MATCH.read_text().replace("[run]\n", '[run]\nprocess_per = "robot"\n', 1))
    grid = {"out": tmp_path, "scenarios": ["midfield"], "strategies": ["qcbr"], "trials": 1}
    assert cli._layout(Plan(compose=MATCH, **grid)) == "one process per role"
    assert cli._layout(Plan(compose=per_robot, **grid)) == "one process per robot"
    assert cli._layout(Plan(compose=per_robot, single_process=True, **grid)) == "single-process"
