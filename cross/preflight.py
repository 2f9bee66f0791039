"""What ``cross launch`` checks before it spawns anything, so that a launch that cannot work fails
at once with one line (exit 2) instead of crash-looping its children.

- **Parameters**: a process's module may offer ``check_params(params: dict) -> None``, raising a
  :class:`ValueError` (best :class:`ParamsError`, which can name the field) with a one-line message
  for parameters it would refuse. The manager calls it with the parameters the process would get,
  for every process, before it opens its hub. It looks for the function in the module that the
  ``[[process]]`` names in ``params_check``, else in the process's own module; a module without
  it is not checked. A module is imported only if its source mentions ``check_params``: importing
  a module runs its top level, which for a ``python -m`` script may be the script itself.
  A ``[[robots]]`` entry is checked whole, by ``check_robots_params(roles, shared, params,
  role_params)`` of its ``params_check`` module (for the project's roles, ``processes.params_check``:
  it also refuses keys no role reads), else by each role module's ``check_params``.
- **Another manager** on this hub (:func:`other_manager`): two launches on one hub fight over the
  same keys and both stall, so the second one refuses to start.
- **The run folder** can be made (:func:`make_run_folder`).
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import sys
from collections.abc import Callable, Iterator
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import zenoh

from cross import keys
from cross.compose import ROLE_MODULE, ROLE_PARAMS_CHECK, Compose, ComposeError, Robots
from cross.compose_processes import process_params, processes, role_units

HOOK = "check_params"
ROBOTS_HOOK = "check_robots_params"
MANAGERS = "@cross/lv/manager/*"
"""Every manager's liveliness token (:func:`cross.keys.manager_liveliness_key`)."""
#: How long the manager listens for the tokens of another manager and of its processes.
PEER_QUERY_TIMEOUT_S = 1.0


class ParamsError(ValueError):
    """Parameters a process would refuse; the message is one line, ``field`` the key at fault."""

    def __init__(self, message: str, field: str = "") -> None:
        super().__init__(message)
        self.field = field


def _hook(module: str, where: str, path: Path, required: bool, name: str = HOOK) -> Callable[..., None] | None:
    """The module's hook ``name``, or None when it has none (refused if ``required``)."""
    try:
        spec = importlib.util.find_spec(module)
    except (ImportError, ValueError):
        spec = None
    if spec is None:
        raise ComposeError(f"{path}: no module named {module!r} - at `{where}`")
    try:
        source = Path(spec.origin).read_text(encoding="utf-8") if spec.origin else ""
    except (OSError, UnicodeDecodeError):
        source = ""
    hook = getattr(_import_quietly(module), name, None) if name in source else None
    if hook is None and required:
        raise ComposeError(f"{path}: module {module!r} has no {name}() - at `{where}`")
    return hook


def _import_quietly(module: str) -> Any:
    """Import ``module`` with file descriptors 1 and 2 on /dev/null: the manager's stdout carries
    only what its processes forward and a refusal is one line on stderr, but an extension may
    print as it loads (pybullet prints its build time)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        return importlib.import_module(module)
    finally:
        for fd, copy in zip((1, 2), saved):
            os.dup2(copy, fd)
            os.close(copy)
        os.close(null)


def _checked(compose: Compose) -> Iterator[tuple[str, str, dict[str, Any], bool, dict[str, Any]]]:
    """(field path, module, params, hook required, the table the params were written in) of every
    process that runs a module."""
    for i, proc in enumerate(compose.process):
        if proc.params_check:
            yield f"$.process[{i}].params_check", proc.params_check, process_params(compose, proc), True, proc.params
        elif proc.module and "PYTHONPATH" not in proc.env:  # else it is importable only in the child
            yield f"$.process[{i}].module", proc.module, process_params(compose, proc), False, proc.params
    # role_units() lists every entry's (robot, role) pairs in file order.
    entry_of = [i for i, entry in enumerate(compose.robots) for _ in entry.robots for _ in entry.roles]
    for i, unit in zip(entry_of, role_units(compose)):
        if not _entry_check(compose.robots[i]):
            yield f"$.robots[{i}].roles", unit["module"], unit["params"], False, compose.robots[i].params


def _entry_check(entry: Robots) -> str:
    """The module that checks a ``[[robots]]`` entry whole, or "" (its role modules check)."""
    return entry.params_check or (ROLE_PARAMS_CHECK if entry.module == ROLE_MODULE else "")


def _check_robots(compose: Compose, path: Path) -> None:
    shared = {"mode": compose.run.mode, **compose.params}
    for i, entry in enumerate(compose.robots):
        if not (module := _entry_check(entry)):
            continue
        hook = _hook(module, f"$.robots[{i}].params_check", path, True, ROBOTS_HOOK)
        try:
            hook(list(entry.roles), shared, entry.params, entry.role_params)
        except ValueError as exc:
            field = getattr(exc, "field", "")
            at = field if field.startswith("$.") else f"$.robots[{i}].{field}" if field else f"$.robots[{i}]"
            raise ComposeError(f"{path}: {exc} - at `{at}`") from None


def check_params(compose: Compose, path: Path) -> None:
    """Run every process's ``check_params`` hook (see the module's docstring); raises
    :class:`ComposeError` naming the file, the field and the value for the first refusal."""
    hooks: dict[str, Callable | None] = {}
    for where, module, params, required, table in _checked(compose):
        if module not in hooks:
            hooks[module] = _hook(module, where, path, required)
        if hooks[module] is None:
            continue
        try:
            hooks[module](params)
        except ValueError as exc:
            field = getattr(exc, "field", "")
            base = where.rsplit(".", 1)[0] + ".params"
            at = f"{base}.{field}" if field in table else f"$.params.{field}" if field in compose.params else base
            raise ComposeError(f"{path}: {exc} - at `{at}`") from None
    _check_robots(compose, path)


def other_manager(session: zenoh.Session, compose: Compose) -> str | None:
    """Why this launch must not start beside a manager its session can see, or None. It must not
    when that manager has its name (one status key for two), when this one joins that manager's
    hub as a client (its children would too), or when a process of that launch holds a token one
    of this launch's processes would declare (both would run it). A robot's manager linked to
    the team hub's manager, with robots of its own, is the per-robot deployment: not refused."""
    managers = _tokens(session, MANAGERS)
    if not managers:
        return None  # tokens without a manager are orphans of a dead one, about to stop by themselves
    z = compose.zenoh
    at = ", ".join(z.connect or z.listen)  # where the other manager was heard: the hub it joined, else its own
    names = sorted(token.rsplit("/", 1)[1] for token in managers)
    if compose.run.name in names or z.mode == "client":
        name = compose.run.name if compose.run.name in names else names[0]
        return f"a manager named {name!r} already runs at {at}: stop it, or give this launch a hub of its own"
    ours = {token for spec in processes(compose) for token in spec.beats.values()}
    taken = sorted(ours & _tokens(session, keys.LIVELINESS))
    if taken:
        return (f"another launch (manager {', '.join(names)}) already runs {taken[0]} at {at}: "
                "stop it, or give this launch a hub of its own")
    return None


def _tokens(session: zenoh.Session, key_expr: str) -> set[str]:
    replies = session.liveliness().get(key_expr, timeout=PEER_QUERY_TIMEOUT_S)
    return {str(reply.ok.key_expr) for reply in replies if reply.ok is not None}


def make_run_folder(compose: Compose, path: Path | str = "compose file") -> Path:
    """A fresh folder for this launch's logs; raises :class:`ComposeError` if it cannot be made."""
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    base = Path(compose.run.folder) / f"{compose.run.name}-{stamp}"
    try:
        base.parent.mkdir(parents=True, exist_ok=True)
        folder, n = base, 1
        while True:  # launches of one second (an experiment's --jobs) take the next free name
            try:
                folder.mkdir()
                return folder
            except FileExistsError:
                n += 1
                folder = base.with_name(f"{base.name}-{n}")
    except OSError as exc:
        raise ComposeError(f"{path}: run folder {compose.run.folder!r} cannot be made: "
                           f"{exc.strerror or exc} - at `$.run.folder`") from None
