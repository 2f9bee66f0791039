"""``cross``: launch, inspect and measure the runtime.

Subcommands: ``launch FILE [--set key=value ...] [--single-process]``, ``status [--json]``,
``echo KEYEXPR [--json] [--count N]``, ``schema``, ``bench transport [--json]``,
``credentials make --team T [--team T ...] --out DIR``, ``doctor [--connect ENDPOINT]
[--expect TEAM/ROBOT,...]``, ``view [--listen HOST:PORT] [--replay FILE]``. Other packages
add subcommands through the entry-point group ``cross.commands``: each entry point is a function
``register(subparsers)`` that adds a parser and sets its ``run(args) -> int`` default, e.g.::

    [project.entry-points."cross.commands"]
    experiment = "experiment.cli:register"

User errors (bad files, flags or settings) print one ``error:`` line and exit with code 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from importlib.metadata import entry_points

import msgspec
import zenoh

from cross import doctor, keys
from cross.compose import ComposeError
from cross.config import ConfigError, SessionConfig, add_session_flags, session_config
from cross.messages import ALL, ENCODING, schema_of
from cross.session import Unreachable
from cross.view import app as view_app

ROLES = ("vision", "localization", "decision", "planning", "control", "communication")
"""The project's six roles: the default role users of ``cross security init --robot``."""

_TOOL_SESSION = SessionConfig(mode="client", listen=[])  # tools join the hub, offer nothing


def _launch(args: argparse.Namespace) -> int:
    from cross import compose, manager

    overrides = list(args.set) + (["run.single_process=true"] if args.single_process else [])
    return manager.launch(compose.load(args.file, overrides), json_lines=args.json, source=args.file,
                          checked=args.checked)


def _status(args: argparse.Namespace) -> int:
    from cross import observe

    cfg = session_config(args, _TOOL_SESSION)
    try:
        statuses = observe.query_status(cfg, args.manager, args.timeout_s)
    except Unreachable:
        print(f"error: no manager is running at {', '.join(cfg.connect)}"
              + (" (or the hub refused these credentials)" if cfg.credentials else ""), file=sys.stderr)
        return 1
    if not statuses:
        print(f"error: no manager answered on {keys.manager_status_key(args.manager)}", file=sys.stderr)
        return 1
    observe.print_status(statuses, args.json)
    return 0


def _echo(args: argparse.Namespace) -> int:
    from cross import observe

    observe.echo(session_config(args, _TOOL_SESSION), args.keyexpr, args.json, args.count)
    return 0


def _doctor(args: argparse.Namespace) -> int:
    return doctor.run(args, session_config(args, _TOOL_SESSION))


def _schema(args: argparse.Namespace) -> int:
    schemas, components = msgspec.json.schema_components(ALL, ref_template="#/$defs/{name}")
    doc = {
        "encoding": ENCODING,
        "messages": {schema_of(cls): ref for cls, ref in zip(ALL, schemas)},
        "$defs": components,
    }
    print(json.dumps(doc, indent=2))
    return 0


def _bench(args: argparse.Namespace) -> int:
    from cross import bench

    result = bench.transport(args.round_trips, over_tls=args.tls)
    print(json.dumps(result) if args.json else json.dumps(result, indent=2))
    return 0


def _credentials(args: argparse.Namespace) -> int:
    from cross import security

    for path in security.make_credentials(args.out, args.team):
        print(path)
    return 0


def _security_init(args: argparse.Namespace) -> int:
    from cross import security, tls

    robots: dict[str, list[int]] = {}
    for text in args.robot:
        team, _, number = text.partition("/")
        if team not in args.team or not number.isdigit():
            raise ConfigError(f"--robot {text!r}: expected TEAM/NUMBER of a --team")
        robots.setdefault(team, []).append(int(number))
    roles = [role for role in args.roles.split(",") if role]
    written = security.make_credentials(args.folder, args.team, robots, roles)
    users = [path.stem for path in written if path.suffix == ".cred"]
    for path in written + tls.make_tls(args.folder, users, args.host or list(tls.DEFAULT_HOSTS)):
        print(path)
    return 0


def parser() -> argparse.ArgumentParser:
    top = argparse.ArgumentParser(prog="cross", description="The Cross runtime over Zenoh.")
    sub = top.add_subparsers(dest="command", required=True)
    _launch_and_watch(sub)
    _tools(sub)
    for ep in entry_points(group="cross.commands"):
        ep.load()(sub)
    return top


def _launch_and_watch(sub) -> None:
    """``launch``, ``status``, ``echo``, ``doctor`` and ``view``: a running system."""
    p = sub.add_parser("launch", help="run a compose file under the manager")
    p.add_argument("file", help="compose file (TOML)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a field by dotted path, e.g. run.mode=realtime, trials=5, blue.strategy=qcbr")
    p.add_argument("--single-process", action="store_true", help="run every role in one process")
    p.add_argument("--json", action="store_true",
                   help="print forwarded result lines as JSON objects, one per line (default: key=value text)")
    p.add_argument("--checked", action="store_true",
                   help="skip the processes' parameter checks: the caller made them on this very launch "
                        "(cross experiment does, for every cell before its grid)")
    p.set_defaults(run=_launch)

    p = sub.add_parser("status", help="show the processes of running managers")
    p.add_argument("--json", action="store_true")
    p.add_argument("--manager", default="*", help="manager name (default: every manager)")
    p.add_argument("--timeout-s", type=float, default=2.0)
    add_session_flags(p)
    p.set_defaults(run=_status)

    p = sub.add_parser("echo", help="print the messages published on a key expression")
    p.add_argument("keyexpr")
    p.add_argument("--json", action="store_true", help="one JSON object per line")
    p.add_argument("--count", type=int, help="stop after N messages")
    add_session_flags(p)
    p.set_defaults(run=_echo)

    p = sub.add_parser("doctor", help="check the hub, the live robots and roles, and the clocks, from this host")
    doctor.add_arguments(p)
    add_session_flags(p)
    p.set_defaults(run=_doctor)

    view_app.add_parser(sub)


def _tools(sub) -> None:
    """``schema``, ``bench``, ``credentials`` and ``security``: no running system needed."""
    p = sub.add_parser("schema", help="print the JSON Schema of every message")
    p.set_defaults(run=_schema)

    p = sub.add_parser("bench", help="measure the runtime")
    p.add_argument("what", choices=["transport"])
    p.add_argument("--json", action="store_true", help="one line of JSON")
    p.add_argument("--round-trips", type=int, default=2000)
    p.add_argument("--tls", action="store_true", help="also the typed round trip over TLS, against tcp")
    p.set_defaults(run=_bench)

    p = sub.add_parser("credentials", help="make the credential files of a secure team network")
    p.add_argument("action", choices=["make"])
    p.add_argument("--team", action="append", required=True, help="a team's user, repeatable")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="folder to write (keep it outside the repository): users.txt and <user>.cred, 0600")
    p.set_defaults(run=_credentials)

    p = sub.add_parser("security", help="make a secure team network's credentials and TLS certificates")
    p.add_argument("action", choices=["init"])
    p.add_argument("folder", metavar="DIR", help="folder to write (keep it outside the repository)")
    p.add_argument("--team", action="append", required=True, help="a team's user, repeatable")
    p.add_argument("--host", action="append", default=[],
                   help="an address or name the hubs are reached at, repeatable (default: 127.0.0.1 and localhost)")
    p.add_argument("--robot", action="append", default=[], metavar="TEAM/NUMBER",
                   help="a user for this robot and one per role of it, repeatable (least privilege)")
    p.add_argument("--roles", default=",".join(ROLES), help=f"the robots' roles (default {','.join(ROLES)})")
    p.set_defaults(run=_security_init)


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        return args.run(args)
    except (ComposeError, ConfigError, keys.KeyChunkError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except zenoh.ZError as exc:  # e.g. a malformed key expression given to echo
        print(f"error: zenoh: {exc}".replace("\n", " "), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
