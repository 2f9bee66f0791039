"""The systemd units of a robot and of the simulator host: `systemd-analyze verify` passes on
both, and their command lines, with the example environment files, are launches that
``cross.compose`` accepts and that agree with each other (the robots' hub is the one the
simulator host listens on)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from cross import cli, compose, compose_processes

from deploy_files import ETC, INSTALLED_CROSS, ROOT, SYSTEMD, env_file, exec_start, unit_settings

ROBOT_UNIT = SYSTEMD / "cross-robot@.service"
SIM_UNIT = SYSTEMD / "cross-sim.service"
CROSS = Path(sys.executable).with_name("cross")
COMPOSE_FILES = {f"{ETC}/robot.toml": str(ROOT / "compose" / "robot.toml"),
                 f"{ETC}/sim_host.toml": str(ROOT / "compose" / "sim_host.toml")}


def _launch(argv: list[str]) -> compose.Compose:
    """The compose file that a ``cross launch`` argv would run, as the manager loads it."""
    assert argv[0] == str(CROSS)
    args = cli.parser().parse_args(argv[1:])
    assert args.command == "launch"
    return compose.load(args.file, args.set)


def _robot_launch(env: dict[str, str], instance: str) -> compose.Compose:
    return _launch(exec_start(ROBOT_UNIT, instance, env, {INSTALLED_CROSS: str(CROSS), **COMPOSE_FILES},
                              "/var/log"))


def test_systemd_analyze_verify_passes_on_both_units(tmp_path):
    analyze = shutil.which("systemd-analyze")
    if analyze is None:
        pytest.skip("systemd-analyze is not installed here (make test installs it with apt-get where it runs as root)")
    for unit in (ROBOT_UNIT, SIM_UNIT):
        # the installed paths replaced by this machine's: verify checks that ExecStart can run
        text = unit.read_text().replace(INSTALLED_CROSS, str(CROSS)).replace(f"{ETC}/", f"{tmp_path}/")
        (tmp_path / unit.name).write_text(text)
    for example in SYSTEMD.glob("*.env"):
        shutil.copy(example, tmp_path)
    done = subprocess.run([analyze, "verify", "--man=no", str(tmp_path / "cross-robot@blue-1.service"),
                           str(tmp_path / SIM_UNIT.name)], capture_output=True, text=True, timeout=120)
    ours = [line for line in (done.stdout + done.stderr).splitlines()
            if "cross-robot@" in line or "cross-sim" in line or str(tmp_path) in line]
    assert done.returncode == 0 and ours == [], done.stdout + done.stderr
    # a unit that verify refuses is refused: the check above can fail
    (tmp_path / "cross-broken.service").write_text(SIM_UNIT.read_text().replace(INSTALLED_CROSS, "/nonexistent/cross"))
    broken = subprocess.run([analyze, "verify", "--man=no", str(tmp_path / "cross-broken.service")],
                            capture_output=True, text=True, timeout=120)
    assert broken.returncode != 0 and "/nonexistent/cross" in broken.stderr


@pytest.mark.parametrize("unit", [ROBOT_UNIT, SIM_UNIT], ids=lambda u: u.name)
def test_a_unit_stops_its_manager_with_a_signal_it_handles_and_gives_it_time_to_stop_its_roles(unit):
    service = unit_settings(unit.read_text())["Service"]
    assert service["KillSignal"] == ["SIGINT"]  # cross.shutdown turns it into a clean stop
    assert service["KillMode"] == ["mixed"], "the signal goes to the manager alone, which stops its roles in reverse order"
    loaded = compose.load(COMPOSE_FILES[f"{ETC}/{'robot.toml' if unit is ROBOT_UNIT else 'sim_host.toml'}"])
    assert float(service["TimeoutStopSec"][0]) >= 3 * loaded.run.stop_timeout_s
    assert service["StandardOutput"] == service["StandardError"] == ["journal"]
    assert service["RestartPreventExitStatus"] == ["2"], "exit 2 is a bad setting: no restart mends it"
    assert service["User"] != ["root"]


def test_the_robot_unit_launches_the_robot_its_environment_file_names_with_the_hub_of_the_sim_host():
    sim_env = env_file(SYSTEMD / "sim.env")
    examples = sorted(SYSTEMD.glob("robot-*.env"))
    assert [p.name for p in examples] == ["robot-blue-1.env", "robot-blue-2.env"]
    for example in examples:
        instance = example.stem.removeprefix("robot-")
        env = env_file(example)
        assert instance == f"{env['CROSS_TEAM']}-{env['CROSS_ROBOT']}", "the instance names the robot"
        assert env["CROSS_HUB"] == sim_env["CROSS_LISTEN"]
        loaded = _robot_launch(env, instance)
        assert loaded.run.name == instance
        assert [(r.team, r.robots) for r in loaded.robots] == [(env["CROSS_TEAM"], [int(env["CROSS_ROBOT"])])]
        assert loaded.zenoh.connect == [env["CROSS_HUB"]] and loaded.zenoh.credentials == f"{ETC}/credentials"
        hub = compose.hub_session(loaded)  # a secure robot: the team hub, as its team's user
        assert hub.credentials == f"{ETC}/credentials/{env['CROSS_TEAM']}.cred"
        assert loaded.run.folder == "/var/log/cross"
    # another team's robot is the same unit with another environment file
    red = _robot_launch({"CROSS_TEAM": "red", "CROSS_ROBOT": "3", "CROSS_HUB": "tcp/10.77.0.9:7447"}, "red-3")
    assert [(r.team, r.robots) for r in red.robots] == [("red", [3])] and red.zenoh.connect == ["tcp/10.77.0.9:7447"]
    assert compose_processes.processes(red)[0].name == "red-3-vision"


def test_the_sim_unit_launches_the_team_hub_where_its_environment_file_says_for_its_trials():
    env = env_file(SYSTEMD / "sim.env")
    loaded = _launch(exec_start(SIM_UNIT, "", env, {INSTALLED_CROSS: str(CROSS), **COMPOSE_FILES}, "/var/log"))
    assert loaded.zenoh.listen == [env["CROSS_LISTEN"]] and loaded.zenoh.connect == []
    assert loaded.params["trials"] == int(env["CROSS_TRIALS"])
    assert loaded.zenoh.credentials == f"{ETC}/credentials" and [p.user for p in loaded.process] == ["sim"]
