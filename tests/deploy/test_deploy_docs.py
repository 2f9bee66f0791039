"""docs/deployment.md keeps its promise: every command in it is run by a test or marked
"(needs real hardware)"; every `cross` command in it parses; the files and outputs it shows are
the real ones."""

from __future__ import annotations

import re
import shlex

from cross import cli, doctor

from deploy_files import ROOT, SYSTEMD

PAGE = ROOT / "docs" / "deployment.md"
HARDWARE = "(needs real hardware"
#: Each command the page shows unmarked, by how it starts, and the test source that runs it.
EXERCISED = {
    "git clone": ("tests/deploy/deploy_files.py", '["git", "clone"'),
    "python3 -m pip wheel --no-deps -w dist .": ("tests/deploy/deploy_files.py", '"pip", "wheel", "--quiet", "--no-deps", "-w"'),
    "python3 -m venv ": ("tests/deploy/deploy_files.py", '"-m", "venv"'),
    "/opt/cross/bin/pip install --no-index --find-links ": (
        "tests/deploy/deploy_files.py", '"install", "--quiet", "--no-index", "--find-links"'),
    "systemd-analyze verify ": ("tests/deploy/test_deploy_systemd.py", '"verify", "--man=no"'),
    "cross security init ": ("tests/netns/test_netns_deploy.py", '"security", "init", str(creds), "--team", "blue"'),
    "cross doctor ": ("tests/netns/test_netns_deploy.py", '"doctor", "--connect", hub'),
    "cross status ": ("tests/netns/test_netns_deploy.py", '"status", "--json", "--manager"'),
}


def _blocks(language: str) -> list[str]:
    return re.findall(rf"^```{language}\n(.*?)^```", PAGE.read_text(), flags=re.M | re.S)


def _commands() -> list[tuple[str, bool]]:
    """Each shell command of the page and whether it is marked as needing real hardware."""
    commands = []
    for block in _blocks("sh"):
        for line in block.replace("\\\n", " ").splitlines():
            command, _, comment = line.partition(" # ")
            if command.strip() and not command.lstrip().startswith(("#", "cd ")):  # cd: not a step
                commands.append((command.strip(), HARDWARE in comment))
    return commands


def test_every_command_is_run_by_a_test_or_marked_as_needing_real_hardware():
    commands = _commands()
    assert len(commands) > 15
    for command, marked in commands:
        if marked:
            continue
        plain = command.removeprefix("sudo ")
        starts = [start for start in EXERCISED if plain.startswith(start)]
        assert starts, f"{command!r}: neither run by a test nor marked {HARDWARE})"
        source, snippet = EXERCISED[starts[0]]
        assert snippet in (ROOT / source).read_text(), f"{command!r}: {source} no longer runs it"


def test_every_cross_command_of_the_page_parses():
    shown = [shlex.split(command.split(" && ")[0]) for command, _ in _commands()]
    crosses = [argv for argv in shown if argv[0] == "cross"]
    assert {argv[1] for argv in crosses} == {"security", "doctor", "status"}
    for argv in crosses:
        cli.parser().parse_args(argv[1:])  # a bad flag would exit 2


def test_the_environment_file_the_page_shows_is_the_example_one():
    [shown] = _blocks("ini")
    assert shown == (SYSTEMD / "robot-blue-1.env").read_text()


def test_the_problem_the_page_shows_for_a_stopped_robot_is_what_doctor_prints():
    findings = doctor.Findings(hub="tcp/10.77.0.1:7447", robots={"blue/1": {"vision"}})
    doctor.judge(findings, ["blue/1", "blue/2"], doctor.MAX_SKEW_S)
    [problem] = findings.problems
    assert problem.line() in [line for block in _blocks("text") for line in block.splitlines()]
