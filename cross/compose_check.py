"""The checks of a compose file that its Structs cannot express: how its entries fit together.
Each refusal is a :class:`~cross.overrides.ComposeError` of one line naming the file and the field."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from cross import keys, links, security
from cross.overrides import ComposeError

if TYPE_CHECKING:
    from cross.compose import Compose, Process

SIM_PROCESS = "sim"
"""The name of the simulator's ``[[process]]`` (the experiment runner looks for it too)."""


def manager_user(compose: Compose) -> str:
    """Whom a manager that connects to another hub authenticates as: ``zenoh.user``, else its
    only robot's user when the credentials folder has one (a robot's own stack), else its only
    team."""
    teams = {entry.team for entry in compose.robots}
    if compose.zenoh.user or len(teams) != 1:
        return compose.zenoh.user
    robots = {robot for entry in compose.robots for robot in entry.robots}
    team = teams.pop()
    if len(robots) == 1 and compose.zenoh.credentials:
        return security.narrowest(compose.zenoh.credentials, team, robots.pop())
    return team


def check(compose: Compose, path: Path) -> None:
    """Raise :class:`ComposeError` for the first thing in ``compose`` (read from ``path``) that
    cannot run."""
    _check_processes(compose, path)
    _check_robots(compose, path)
    _check_session(compose, path)
    _check_names(compose, path)
    _check_liveliness(compose, path)
    _check_trials(compose, path)


def _check_processes(compose: Compose, path: Path) -> None:
    names = [p.name for p in compose.process]
    for i, proc in enumerate(compose.process):
        if bool(proc.module) == bool(proc.command):
            raise ComposeError(
                f"{path}: process {proc.name!r}: give exactly one of `module` and `command` - at `$.process[{i}]`"
            )
        if names.count(proc.name) > 1:
            raise ComposeError(f"{path}: process name {proc.name!r} is used twice - at `$.process[{i}].name`")


def _check_liveliness(compose: Compose, path: Path) -> None:
    for i, proc in enumerate(compose.process):
        for token in proc.liveliness or ():
            if heartbeat_of(token) is None:
                raise ComposeError(f"{path}: {token!r} is not a role's or the bridge's liveliness token "
                                   f"(@cross/lv/<team>/<robot>/<role>, {keys.SIM_LIVELINESS}) - at `$.process[{i}].liveliness`")
        if proc.heartbeat and not tokens_of(proc):
            # Its heartbeats would count for nobody, and it would be killed as hung.
            raise ComposeError(f"{path}: process {proc.name!r} is watched by its heartbeat: name the liveliness "
                               f"tokens it declares, or set heartbeat = false - at `$.process[{i}].liveliness`")


def _check_robots(compose: Compose, path: Path) -> None:
    for i, entry in enumerate(compose.robots):
        try:
            keys.team_chunk(entry.team)
        except keys.KeyChunkError as exc:
            raise ComposeError(f"{path}: {exc} - at `$.robots[{i}].team`") from None
        if not entry.robots:
            raise ComposeError(f"{path}: expected at least one robot - at `$.robots[{i}].robots`")
        if "{role}" not in entry.module and len(entry.roles) > 1:
            raise ComposeError(
                f"{path}: several roles need `{{role}}` in the module - at `$.robots[{i}].module`"
            )
        for role in entry.role_params:
            if role not in entry.roles:
                raise ComposeError(f"{path}: {role!r} is not one of this entry's roles - at `$.robots[{i}].role_params`")


def _check_session(compose: Compose, path: Path) -> None:
    if compose.zenoh.credentials:
        for i, proc in enumerate(compose.process):
            if not proc.user:
                raise ComposeError(f"{path}: a secure launch needs the user of process {proc.name!r} - at `$.process[{i}].user`")
        if compose.run.single_process and len({entry.team for entry in compose.robots}) > 1:
            raise ComposeError(f"{path}: a secure single process can hold one team's credential only - at `$.run.single_process`")
        if (compose.zenoh.connect or compose.zenoh.mode == "client") and not manager_user(compose):
            raise ComposeError(f"{path}: whom this manager connects as: set the user - at `$.zenoh.user`")
    elif compose.zenoh.tls:
        raise ComposeError(f"{path}: tls needs the credentials folder its certificates are in - at `$.zenoh.credentials`")
    _check_best_effort_udp(compose, path)
    if compose.zenoh.mode == "client" and not compose.zenoh.connect:
        raise ComposeError(f"{path}: a client manager needs the hub to connect to - at `$.zenoh.connect`")


def _check_names(compose: Compose, path: Path) -> None:
    seen: set[tuple[str, int, str]] = set()
    for entry in compose.robots:
        for robot in entry.robots:
            for role in entry.roles:
                if (entry.team, robot, role) in seen:
                    raise ComposeError(f"{path}: {entry.team} robot {robot} runs {role} twice - at `$.robots`")
                seen.add((entry.team, robot, role))
    # A role's process is named team-robot-role, a robot's team-robot (compose_processes): a [[process]]
    # of that name would run beside it.
    taken = {f"{team}-{robot}-{role}" for team, robot, role in seen} | {f"{team}-{robot}" for team, robot, _ in seen} \
        | ({"roles"} if compose.run.single_process else set())
    for i, proc in enumerate(compose.process):
        if proc.name in taken:
            raise ComposeError(f"{path}: process name {proc.name!r} is that of a role's process - at `$.process[{i}].name`")


def _check_trials(compose: Compose, path: Path) -> None:
    """``trials`` decides whether a launch ends by itself (:func:`cross.compose_processes.finite`): a
    whole number >= 0 wherever it is given."""
    tables = [("$.params", compose.params)]
    tables += [(f"$.process[{i}].params", proc.params) for i, proc in enumerate(compose.process)]
    tables += [(f"$.robots[{i}].params", entry.params) for i, entry in enumerate(compose.robots)]
    for where, params in tables:
        trials = params.get("trials", 0)
        if isinstance(trials, bool) or not isinstance(trials, int) or trials < 0:
            raise ComposeError(f"{path}: trials {trials!r}: expected a whole number >= 0 (0: until stopped) - at `{where}.trials`")


def heartbeat_of(token: str) -> str | None:
    """The heartbeat key of the node that declares the liveliness token ``token``
    (``@cross/lv/<team>/<robot>/<role>`` beats on ``cross/<team>/<robot>/<role>/heartbeat``, the
    bridge's token on :data:`~cross.keys.SIM_HEARTBEAT`), or None if ``token`` is neither."""
    if token == keys.SIM_LIVELINESS:
        return keys.SIM_HEARTBEAT
    parts = token.split("/")
    if len(parts) != 5 or parts[:2] != ["@cross", "lv"]:
        return None
    try:
        return keys.heartbeat_key(parts[2], parts[3], parts[4])
    except keys.KeyChunkError:
        return None


def tokens_of(proc: Process) -> list[str]:
    """The liveliness tokens a ``[[process]]`` declares: its ``liveliness``, by default the
    bridge's for the process named ``sim`` (the simulator, as the experiment runner names it)."""
    if proc.liveliness is not None:
        return list(proc.liveliness)
    return [keys.SIM_LIVELINESS] if proc.name == SIM_PROCESS else []


def _check_best_effort_udp(compose: Compose, path: Path) -> None:
    z, where = compose.zenoh, "at `$.zenoh.best_effort_udp`"
    if not z.best_effort_udp:
        return
    if compose.run.mode != "realtime":
        raise ComposeError(f"{path}: best_effort_udp needs run.mode = \"realtime\": lockstep traffic must lose nothing - {where}")
    if z.tls:
        raise ComposeError(f"{path}: best_effort_udp cannot be combined with tls: its udp/ links are not encrypted - {where}")
    if not links.pairable(z.connect if z.mode == "client" else z.listen + z.connect):
        raise ComposeError(f"{path}: best_effort_udp needs a plain tcp/ endpoint in zenoh.listen or zenoh.connect to pair a udp/ link with - {where}")
