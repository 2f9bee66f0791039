"""What a compose file expands into: the processes of a launch, in start order, each with its
command, environment, restart policy and the heartbeats and liveliness tokens the manager
watches it by; the roles' units and parameters; whether the launch ends by itself."""

from __future__ import annotations

import json
import sys
from typing import Any

from cross import keys, security
from cross.compose import Compose, Process, ProcessSpec, Robots
from cross.compose_check import heartbeat_of, tokens_of


def _narrowest(compose: Compose, units: list[dict[str, Any]]) -> str:
    """The narrowest user that may act for every one of ``units`` (one team's): one role's, one
    robot's, else the team's."""
    if not compose.zenoh.credentials:
        return ""
    robots = {unit["robot"] for unit in units}
    robot = robots.pop() if len(robots) == 1 else None
    role = units[0]["role"] if len(units) == 1 else None
    return security.narrowest(compose.zenoh.credentials, units[0]["team"], robot, role)


def _credential_env(compose: Compose, user: str) -> dict[str, str]:
    if not compose.zenoh.credentials:
        return {}
    return {"CROSS_ZENOH_CREDENTIALS": str(security.credential_path(compose.zenoh.credentials, user))}


def _role_params(compose: Compose, entry: Robots, role: str) -> dict[str, Any]:
    return {"mode": compose.run.mode, **compose.params, **entry.params, **entry.role_params.get(role, {})}


def role_units(compose: Compose) -> list[dict[str, Any]]:
    """Every (team, robot, role) of the ``[[robots]]`` entries, with its module and params, in
    file order: what :mod:`cross.multirole` runs in one process."""
    return [
        {"role": role, "module": entry.module.format(role=role), "team": entry.team, "robot": robot,
         "params": _role_params(compose, entry, role)}
        for entry in compose.robots
        for robot in entry.robots
        for role in entry.roles
    ]


def _roles_host(compose: Compose, specs: list[ProcessSpec]) -> ProcessSpec | None:
    """The process that runs a single-process launch's roles itself: the first with
    ``hosts_roles``, unless the launch is secure (each credential names one user, and the roles
    present their team's)."""
    if compose.zenoh.credentials:
        return None
    return next((spec for proc, spec in zip(compose.process, specs) if proc.hosts_roles), None)


def process_params(compose: Compose, proc: Process) -> dict[str, Any]:
    """What a ``[[process]]`` with a module gets as ``--params-json``."""
    return {"mode": compose.run.mode, **compose.params, **proc.params}


def finite(compose: Compose) -> bool:
    """Whether the launch ends by itself: an ``exit_with`` process is given ``trials`` > 0."""
    return any(proc.exit_with and process_params(compose, proc).get("trials", 0) > 0 for proc in compose.process)


def _beats(tokens: list[str]) -> dict[str, str]:
    return {heartbeat_of(token): token for token in tokens}


def _unit_tokens(units: list[dict[str, Any]]) -> list[str]:
    return [keys.liveliness_key(u["team"], u["robot"], u["role"]) for u in units]


def _process_spec(compose: Compose, proc: Process) -> ProcessSpec:
    python = sys.executable
    if proc.module:
        argv = [python, "-m", proc.module, "--params-json", json.dumps(process_params(compose, proc)), *proc.args]
    else:
        argv = [part.replace("{python}", python) for part in proc.command] + list(proc.args)
    return ProcessSpec(
        name=proc.name, argv=argv, env={**_credential_env(compose, proc.user), **proc.env},
        exit_with=proc.exit_with, forward_stdout=proc.forward_stdout, heartbeat=proc.heartbeat,
        restart=proc.restart or compose.run.restart.policy, beats=_beats(tokens_of(proc)), needed=proc.needed,
    )


def _multirole(compose: Compose, name: str, units: list[dict[str, Any]]) -> ProcessSpec:
    """A ``cross.multirole`` process named ``name`` running ``units`` on one session, with the
    narrowest credential that may act for all of them."""
    return ProcessSpec(
        name=name, argv=[sys.executable, "-m", "cross.multirole", "--units-json", json.dumps(units)],
        env=_credential_env(compose, _narrowest(compose, units)), restart=compose.run.restart.policy,
        beats=_beats(_unit_tokens(units)),
    )


def _robot_processes(compose: Compose, units: list[dict[str, Any]]) -> list[ProcessSpec]:
    """One process for each robot, named ``<team>-<robot>``, with its roles in file order."""
    robots: dict[tuple[str, int], list[dict[str, Any]]] = {}
    for unit in units:
        robots.setdefault((unit["team"], unit["robot"]), []).append(unit)
    return [_multirole(compose, f"{team}-{robot}", own) for (team, robot), own in robots.items()]


def processes(compose: Compose) -> list[ProcessSpec]:
    """The processes of a launch in start order: ``[[process]]`` entries, then the roles (one
    process each, or one for each robot with ``run.process_per = "robot"``; with
    ``run.single_process``, all inside the ``[[process]]`` that ``hosts_roles``, or else in a
    single ``roles`` process). Each knows the heartbeat keys and liveliness tokens of the nodes
    it runs."""
    specs = [_process_spec(compose, proc) for proc in compose.process]
    units = role_units(compose)
    if compose.run.single_process and units:
        host = _roles_host(compose, specs)
        if host is not None:
            host.argv += ["--units-json", json.dumps(units)]
            host.beats = {**host.beats, **_beats(_unit_tokens(units))}
        else:
            specs.append(_multirole(compose, "roles", units))
        return specs
    if compose.run.process_per == "robot":
        return specs + _robot_processes(compose, units)
    python, policy = sys.executable, compose.run.restart.policy
    for unit in units:
        specs.append(ProcessSpec(
            name=f"{unit['team']}-{unit['robot']}-{unit['role']}",
            argv=[python, "-m", unit["module"], "--team", unit["team"], "--robot", str(unit["robot"]),
                  "--params-json", json.dumps(unit["params"])],
            env=_credential_env(compose, _narrowest(compose, [unit])), restart=policy, beats=_beats(_unit_tokens([unit])),
        ))
    return specs
