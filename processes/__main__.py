"""``python -m processes bench [--json]``: see :mod:`processes.bench`."""

from __future__ import annotations

import argparse
import sys

from processes import bench


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m processes")
    subparsers = parser.add_subparsers(required=True)
    bench.register(subparsers)
    args = parser.parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
