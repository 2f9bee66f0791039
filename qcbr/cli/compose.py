"""``qcbr compose R1 R2`` (A∠B, B∠C -> every possible A∠C) and ``qcbr compose --table`` (GQR files)."""

from __future__ import annotations

import argparse
from pathlib import Path

from qcbr import eopra
from qcbr.cli.output import emit
from qcbr.composition import compose
from qcbr.composition_table import CompositionTable
from qcbr.errors import QcbrError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "compose",
        help="OPRA_m composition of two relations, or the whole table in GQR format",
        description="R1 is A∠B and R2 is B∠C, each 'i_j' or 's_k'; prints every possible A∠C. "
        "With --table, writes the whole composition table as a GQR .comp file.",
    )
    p.add_argument("r1", nargs="?", help="relation A∠B, e.g. 1_1 or s_0")
    p.add_argument("r2", nargs="?", help="relation B∠C")
    p.add_argument("--m", type=int, default=eopra.M, help="OPRA granularity (default %(default)s)")
    p.add_argument("--table", action="store_true", help="write the whole table (needs --out)")
    p.add_argument("--out", type=Path, help="with --table: the GQR .comp file to write")
    p.add_argument("--conv", type=Path, help="with --table: also write the GQR .conv converse file")
    p.add_argument("--cache-dir", type=Path, default=None,
                   help="table cache folder (default $QCBR_CACHE_DIR, $XDG_CACHE_HOME/qcbr or ~/.cache/qcbr)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    if args.m < 1:
        raise QcbrError(f"--m must be a positive integer, got {args.m}")
    if args.table:
        return _write_table(args)
    if args.r1 is None or args.r2 is None:
        raise QcbrError("give two relations R1 R2 (e.g. 'qcbr compose 1_1 1_1'), or --table --out FILE")
    names = sorted(compose(args.r1, args.r2, args.m))
    emit(names, args.json, " ".join(names))
    return 0


def _write_table(args: argparse.Namespace) -> int:
    if args.r1 is not None:
        raise QcbrError("--table writes the whole table: give no relations")
    if args.out is None:
        raise QcbrError("--table needs --out FILE (the GQR .comp file to write)")
    table = CompositionTable.load_or_build(args.m, args.cache_dir)
    written = {"comp": _write(args.out, table.gqr_comp())}
    if args.conv is not None:
        written["conv"] = _write(args.conv, table.gqr_conv())
    n = len(table.names)
    emit({"m": args.m, "relations": n, "entries": n * n, **written}, args.json,
         f"OPRA_{args.m}: {n * n} entries over {n} relations written to {', '.join(written.values())}")
    return 0


def _write(path: Path, text: str) -> str:
    try:
        path.write_text(text)
    except OSError as err:
        raise QcbrError(f"{path}: cannot write: {err.strerror}") from None
    return str(path)
