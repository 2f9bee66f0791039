"""``python -m sim_bridge``: ``bench [--json]``, ``replay FILE --out PATH``, ``bridge ...``.

``bridge`` takes the flags of :mod:`sim_bridge.bridge`. User errors print one ``error:`` line and
exit 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["bridge"]:
        from sim_bridge import bridge

        return bridge.main(argv[1:])
    parser = argparse.ArgumentParser(prog="python -m sim_bridge", description="The PyBullet backend.")
    commands = parser.add_subparsers(dest="command", required=True)
    bench = commands.add_parser("bench", help="simulated seconds per wall-clock second")
    bench.add_argument("--json", action="store_true", help="print one JSON object")
    replay = commands.add_parser("replay", help="draw a recorded trial top-down")
    replay.add_argument("recording", help="a truth-*.jsonl file written by the bridge's --record-dir")
    replay.add_argument("--out", required=True, help="output file: .png (a strip of frames) or .gif (animated)")
    replay.add_argument("--frames", type=int, default=6, help="frames of a PNG strip (default 6)")
    commands.add_parser("bridge", help="the bridge process (see python -m sim_bridge.bridge --help)")
    args = parser.parse_args(argv)
    if args.command == "bench":
        from sim_bridge import bench

        return bench.run(args.json)
    from sim_bridge import replay as replay_module

    return replay_module.main(args.recording, args.out, args.frames)


if __name__ == "__main__":
    raise SystemExit(main())
