"""The ``qcbr`` command line: one module per subcommand, each exposing ``register(subparsers)``.

A subcommand's handler takes the parsed arguments and returns the exit code. A :class:`QcbrError`
(bad input a user can cause) is printed as one line on stderr with exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from qcbr.errors import QcbrError

# Subcommand modules, in the order ``qcbr --help`` lists them.
COMMANDS = ("relation", "cnd", "casebase", "retrieve", "compose", "reuse", "bench", "demo")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="qcbr", description="Qualitative case-based reasoning (Q-CBR) with EOPRA_6 relations."
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"qcbr.cli.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except QcbrError as err:
        print(f"qcbr {args.command}: error: {err}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. piped into head
        return 0


if __name__ == "__main__":
    sys.exit(main())
