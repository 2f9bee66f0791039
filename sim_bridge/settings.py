"""The bridge's settings: one Struct, read from a compose file's parameters and from the flags.

:class:`Settings` declares every setting once, with its bounds (``msgspec.Meta``) and its help;
the command line is generated from it, and ``--params-json`` (the manager's way: a compose
file's parameters) gives the same fields by name. A flag given on the command line wins over
its key. Keys meant for other processes of the launch are ignored. :func:`check` validates a
parameter table without starting anything, so a launcher can refuse a bad one before spawning.
"""

from __future__ import annotations

import argparse
import re
import types
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal, Union, get_args, get_origin, get_type_hints

import msgspec
from msgspec import Meta

from cross.config import add_session_flags, params_json
from sim_bridge.perception import SCALE_MAX, PerceptionError, resolve
from sim_bridge.scenario import Scenario, load_scenario

RESULT_FIELDS = ("scenario", "seed", "trial", "outcome", "t_outcome_s", "deadline_misses", "errors")
_SEED_MAX = 2**32 - 1  # numpy's seed sequences take more, but a seed is a name, not a quantity


class UsageError(Exception):
    """A setting that cannot be used; one line for the user."""


class Settings(msgspec.Struct, kw_only=True):
    """Every setting of the bridge (the flags are these names with dashes)."""

    scenario: Annotated[str, Meta(description="packaged scenario name (midfield, wing, ...) or a TOML file")]
    seed: Annotated[int, Meta(ge=0, le=_SEED_MAX, description="the seed of every random draw")] = 0
    trials: Annotated[int, Meta(ge=0, description="how many trials to play; 0 plays until interrupted")] = 1
    first_trial: Annotated[int, Meta(ge=0, description="number of the first trial")] = 0
    mode: Annotated[Literal["lockstep", "realtime"], Meta(description="lockstep or realtime")] = "lockstep"
    absent: Annotated[list[str], Meta(description="leave this robot out of the world, e.g. red/1; repeatable",
                                      extra={"metavar": "TEAM/ROBOT"})] = []
    vision_noise: Annotated[float, Meta(ge=0.0, le=100.0, description="camera noise factor")] = 1.0
    perception: Annotated[str | None, Meta(description="perception profile: clean, kidsize, harsh "
                                           "(default: the scenario's, else clean)")] = None
    perception_scale: Annotated[Annotated[float, Meta(ge=0.0, le=SCALE_MAX)] | None, Meta(description=(
        "scale of the profile's departure from clean: 0 clean, 1 the profile, 2 twice as far "
        "(default: the scenario's with its profile, else 1)"))] = None
    limbs: Annotated[bool, Meta(description=(
        "build the humanoids' visual limbs, posed every tick (for a PyBullet viewer: no camera image "
        "is rendered, so play needs none, and a physics step with them costs twice)"))] = False
    tick_deadline_s: Annotated[float, Meta(gt=0.0, le=3600.0,
                                           description="lockstep: longest wait for a tick's commands")] = 1.0
    startup_timeout_s: Annotated[float, Meta(gt=0.0, le=86400.0,
                                             description="longest wait for every robot's first command")] = 60.0
    record_dir: Annotated[str | None, Meta(description="record each trial's truth stream into this folder")] = None
    record_trials: Annotated[Annotated[int, Meta(ge=1)] | None, Meta(description=(
        "with record_dir: record only this many trials, from first_trial on (none: every trial)"))] = None
    tags: Annotated[dict[str, str], Meta(description="copied into every result line, e.g. strategy=qcbr; repeatable",
                                         extra={"flag": "--tag", "metavar": "KEY=VALUE"})] = {}


@dataclass(frozen=True)
class Options:
    """The settings checked for meaning: the scenario loaded, the robots left out."""

    settings: Settings
    scenario: Scenario
    absent: frozenset[str]
    record_dir: Path | None


def _fields() -> list[tuple[str, Any, Meta]]:
    hints = get_type_hints(Settings, include_extras=True)
    out = []
    for name in Settings.__struct_fields__:
        kind, meta = get_args(hints[name])[:2]
        out.append((name, kind, meta))
    return out


def _flag(name: str, meta: Meta) -> str:
    return (meta.extra or {}).get("flag", "--" + name.replace("_", "-"))


def add_settings_flags(parser: argparse.ArgumentParser) -> None:
    """One flag per setting, each defaulting to None so that ``--params-json`` can give it."""
    defaults = Settings.__struct_defaults__
    offset = len(Settings.__struct_fields__) - len(defaults)
    for i, (name, kind, meta) in enumerate(_fields()):
        value = defaults[i - offset] if i >= offset else None
        shown = repr(value) if isinstance(value, (int, float, str)) else "none"  # lists, tables: empty
        default = "required" if i < offset else f"default {shown}"
        spec: dict[str, Any] = {"dest": name, "help": f"{meta.description} ({default})"}
        if "metavar" in (meta.extra or {}):
            spec["metavar"] = meta.extra["metavar"]
        origin = get_origin(kind)
        if origin in (Union, types.UnionType):  # optional: the flag takes the other type
            kind = next(arg for arg in get_args(kind) if arg is not type(None))
            kind = get_args(kind)[0] if get_origin(kind) is Annotated else kind
            origin = get_origin(kind)
        if origin in (list, dict):
            spec["action"] = "append"
        elif origin is Literal:
            spec["choices"] = get_args(kind)
        elif kind is bool:
            spec["action"] = argparse.BooleanOptionalAction
        elif kind in (int, float):
            spec["type"] = kind
        parser.add_argument(_flag(name, meta), **spec)


def _tags(items: list[str]) -> dict[str, str]:
    tags = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise UsageError(f"--tag {item!r}: expected KEY=VALUE")
        tags[name] = value
    return tags


def settings_of(params: Mapping[str, Any], flags: Mapping[str, Any] | None = None) -> Settings:
    """The settings of ``params`` (a compose file's table; other processes' keys are ignored),
    with the flags given (not None) laid over them; raises UsageError naming the bad field."""
    table = {k: v for k, v in params.items() if k in Settings.__struct_fields__}
    for name, value in (flags or {}).items():
        if value is not None:
            table[name] = _tags(value) if name == "tags" else value
    if "scenario" not in table:
        raise UsageError("--scenario: required (a packaged scenario name or a TOML file)")
    try:
        return msgspec.convert(table, Settings)
    except msgspec.ValidationError as error:
        # msgspec says "<what was expected> - at `$.<field>...`": name the flag and the value
        expected, _, where = str(error).partition(" - at `$.")
        name = re.match(r"[a-z_]*", where).group()
        flags = {n: _flag(n, m) for n, _, m in _fields()}
        raise UsageError(f"{flags.get(name, 'settings')} {table.get(name)!r}: {expected}") from None


def options_of(settings: Settings) -> Options:
    """The settings checked against the scenario; raises ScenarioError or UsageError."""
    scenario = load_scenario(settings.scenario)
    robots = [placement.key for placement in scenario.robots]
    for robot in settings.absent:
        if robot not in robots:
            raise UsageError(f"--absent {robot}: no such robot in scenario {scenario.name} (robots: {', '.join(robots)})")
    for name in settings.tags:
        if name in RESULT_FIELDS:
            raise UsageError(f"--tag {name}: would hide the result field of that name")
    record_dir = None if settings.record_dir is None else Path(settings.record_dir)
    return Options(settings=settings, scenario=_with_perception(scenario, settings), absent=frozenset(settings.absent),
                   record_dir=record_dir)


def _with_perception(scenario: Scenario, settings: Settings) -> Scenario:
    """The scenario with the settings' perception profile, which wins over its own (a profile
    named without a scale is at scale 1); raises UsageError naming the flag."""
    if settings.perception is None and settings.perception_scale is None:
        return scenario
    name = scenario.perception if settings.perception is None else settings.perception
    scale = settings.perception_scale
    if scale is None:
        scale = scenario.perception_scale if settings.perception is None else 1.0
    try:
        resolve(name, scale)
    except PerceptionError as error:
        field, _, rest = str(error).partition(" ")
        raise UsageError(f"--{field.replace('_', '-')} {rest}") from None
    return msgspec.structs.replace(scenario, perception=name, perception_scale=scale)


def check(params: Mapping[str, Any]) -> None:
    """Validate a compose file's parameters for the bridge without starting anything; raises
    ScenarioError or UsageError with one line."""
    options_of(settings_of(params))


def build_parser() -> argparse.ArgumentParser:
    """The bridge's command line: its settings, ``--params-json``, ``--units-json`` and the session."""
    parser = argparse.ArgumentParser(prog="python -m sim_bridge.bridge",
                                     description="The bridge process: plays trials of a scenario over zenoh.")
    add_settings_flags(parser)
    parser.add_argument("--params-json", default="{}", help="the settings as a JSON object (the manager's way)")
    parser.add_argument("--units-json", default="[]",
                        help="roles to run inside this process, as cross.multirole takes them (a single-process launch)")
    add_session_flags(parser)
    return parser


def parse_options(args: argparse.Namespace) -> Options:
    """The options of the command line over those of ``--params-json``."""
    return options_of(settings_of(params_json(args.params_json), {name: getattr(args, name) for name in Settings.__struct_fields__}))

