"""The Dockerfile and compose/docker-compose.yml, checked where no container can run: the
Dockerfile's instructions as Docker's parser reads them (a wheel built in one stage, installed
without an index into a slim Python 3.11 run by an unprivileged user), every file it copies in
the build context, and the compose file's services launching compose files that load and agree
with each other and with the simulator's scenario."""

from __future__ import annotations

import ipaddress
import re
import shlex
import tomllib
from pathlib import Path

import yaml
from dockerfile_parse import DockerfileParser

from cross import cli, compose
from sim_bridge.scenario import load_scenario

from deploy_files import ROOT

DOCKERFILE = ROOT / "Dockerfile"
COMPOSE_YML = ROOT / "compose" / "docker-compose.yml"
IMAGE = "cross-qcbr:latest"


def _stages() -> list[list[dict]]:
    """The Dockerfile's instructions, comments aside, one list per stage (each from its FROM)."""
    stages: list[list[dict]] = []
    for item in DockerfileParser(path=str(DOCKERFILE)).structure:
        if item["instruction"] == "FROM":
            stages.append([])
        if item["instruction"] != "COMMENT":
            stages[-1].append(item)
    return stages


def _values(stage: list[dict], instruction: str) -> list[str]:
    return [item["value"] for item in stage if item["instruction"] == instruction]


def _ignored(path: str, patterns: list[str]) -> bool:
    """Whether .dockerignore ``patterns`` keep ``path`` (or a folder it is in) out of the context."""
    def regex(pattern: str) -> str:
        out, i = "", 0
        while i < len(pattern):
            for token, sub in (("**/", "(?:.*/)?"), ("**", ".*"), ("*", "[^/]*"), ("?", "[^/]")):
                if pattern.startswith(token, i):
                    out, i = out + sub, i + len(token)
                    break
            else:
                out, i = out + re.escape(pattern[i]), i + 1
        return out

    parts = Path(path).parts
    prefixes = ["/".join(parts[:n]) for n in range(1, len(parts) + 1)]
    ignored = False
    for pattern in patterns:
        negated = pattern.startswith("!")
        if any(re.fullmatch(regex(pattern.lstrip("!").strip("/")), p) for p in prefixes):
            ignored = not negated
    return ignored


def _dockerignore() -> list[str]:
    lines = (ROOT / ".dockerignore").read_text().splitlines()
    return [line.strip() for line in lines if line.strip() and not line.startswith("#")]


def test_the_dockerfile_builds_a_wheel_and_installs_it_offline_into_a_slim_python_run_unprivileged():
    stages = _stages()
    assert len(stages) >= 2, "multi-stage: the wheel is built in a stage of its own"
    for stage in stages:
        assert stage[0]["value"].split()[0] == "python:3.11-slim"
    build, final = stages[0], stages[-1]
    assert build[0]["value"].split()[-2:] == ["AS", "build"]
    assert any(run.startswith("pip wheel ") and "--wheel-dir /wheels" in run for run in _values(build, "RUN"))
    installs = [run for run in _values(final, "RUN") if "pip install" in run]
    assert installs and all("--no-index" in run and "from=build" in run for run in installs), installs
    users = _values(final, "USER")
    assert users and users[-1] not in ("root", "0"), "the image runs as an unprivileged user"
    assert any(run.startswith("useradd ") and run.split()[-1] == users[-1] for run in _values(final, "RUN"))
    assert _values(final, "CMD")[-1].startswith('["cross"')


def test_every_file_the_dockerfile_copies_is_in_the_build_context_and_the_packages_are_all_there():
    patterns = _dockerignore()
    copied = []
    for stage in _stages():
        for value in _values(stage, "COPY"):
            words = value.split()
            if any(w.startswith("--from") for w in words):
                continue
            for source in [w for w in words if not w.startswith("--")][:-1]:
                assert (ROOT / source).exists(), f"COPY {source}: not in the repository"
                assert not _ignored(source.rstrip("/"), patterns), f"COPY {source}: left out by .dockerignore"
                copied.append(source.rstrip("/"))
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    packages = {name.rstrip("*") for name in project["tool"]["setuptools"]["packages"]["find"]["include"]}
    assert packages | {"pyproject.toml", project["project"]["readme"], "compose"} == set(copied)
    # what the context leaves out: the history, the environment, every credential
    for path in (".git/HEAD", ".venv/bin/python", "credentials/blue.cred", "compose/credentials/users.txt",
                 "x.cred", "cross/__pycache__/cli.cpython-311.pyc", "tests/deploy/test_deploy_docker.py"):
        assert _ignored(path, patterns), path
    assert not _ignored("cross/cli.py", patterns) and not _ignored("compose/robot.toml", patterns)


def _launch(service: dict) -> compose.Compose:
    argv = shlex.split(service["command"])
    assert argv[0] == "cross"
    args = cli.parser().parse_args(argv[1:])
    assert args.command == "launch" and (ROOT / args.file).is_file(), args.file
    return compose.load(ROOT / args.file, args.set)


def test_the_compose_services_build_the_image_and_launch_compose_files_that_load_and_agree():
    doc = yaml.safe_load(COMPOSE_YML.read_text())
    services = doc["services"]
    final = _stages()[-1]
    subnet = ipaddress.ip_network(doc["networks"]["team"]["ipam"]["config"][0]["subnet"])
    for name, service in services.items():
        assert service["image"] == IMAGE
        context = (COMPOSE_YML.parent / service["build"]["context"]).resolve()
        assert context == ROOT and (context / service["build"]["dockerfile"]) == DOCKERFILE, name
        # the compose file it launches is where the image puts it
        assert service["working_dir"] == _values(final, "WORKDIR")[-1]
        assert "compose/ compose/" in _values(final, "COPY")
        assert ipaddress.ip_address(service["networks"]["team"]["ipv4_address"]) in subnet
    addresses = [s["networks"]["team"]["ipv4_address"] for s in services.values()]
    assert len(set(addresses)) == len(addresses)

    sim = _launch(services["sim"])
    [hub] = sim.zenoh.listen
    assert hub == f"tcp/{services['sim']['networks']['team']['ipv4_address']}:7447"
    [bridge] = sim.process
    assert bridge.user == "sim"
    robots = {name: _launch(s) for name, s in services.items() if name != "sim"}
    played = set()
    for name, robot in robots.items():
        [entry] = robot.robots
        [number] = entry.robots
        assert name == robot.run.name == f"{entry.team}-{number}"
        assert robot.zenoh.connect == [hub] and "sim" in services[name]["depends_on"]
        assert entry.params["team_robots"] == sorted(r.robots[0].robots[0] for r in robots.values()
                                                     if r.robots[0].team == entry.team)
        played.add(f"{entry.team}/{number}")
    for loaded, service in [(sim, services["sim"]), *((robots[n], services[n]) for n in robots)]:
        [volume] = service["volumes"]
        assert loaded.zenoh.credentials == volume.split(":")[-2], "the mounted credentials are the ones used"
    scenario = load_scenario(bridge.params["scenario"])
    assert {p.key for p in scenario.robots} - set(bridge.params["absent"]) == played
