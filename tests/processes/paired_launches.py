"""Two trees' multi-process bench trials at the same time, round after round (docs/performance.md,
"Where a multi-process tick goes"): ``experiment.bench.play(1, 0, False)``, the bench's 2 v 2
trial with every role a process of its own, of each tree started together, each with its own
``TMPDIR``, so that both see the host at the same moments. The figure to compare is each launch's
CPU per simulated second within a round; two launches of 25 processes on two cores crowd each
other, so the absolute figures are higher than a launch's alone.

    .venv/bin/python tests/processes/paired_launches.py --rounds 4 [--alone] [--single-process] \\
        [--set NAME:KEY=VALUE ...] NAME=CLONE NAME=CLONE

With ``--alone`` each round plays the trees one after the other instead, each with the machine to
itself: the figures a launch has alone, at the cost of the host's moment changing between them.
The order alternates from round to round: a tree played against itself this way, eight rounds
always in the same order, played the second time 1.196× faster at the median.
``--single-process`` plays the bench's single-process trial (``play(1, 0, True)``) instead.
``--set NAME:KEY=VALUE`` gives tree NAME's launches a ``cross launch --set`` override: one tree
played in two layouts, ``role=CLONE robot=CLONE --set 'robot:run.process_per="robot"'``, or
the baseline's layout against another of today's.

Both trees run on this checkout's ``.venv``; an environment variable ``PY_NAME`` gives tree NAME
an interpreter of its own (a venv with the same packages), as for ``paired_grids.sh``.

Each CLONE is a checkout that has ``experiment/bench.py`` (or ``processes/bench.py``, where the
baseline ``ca04711`` has the same ``play``). Prints one JSON line per round and then the
summary: per tree its rounds' CPU-s per simulated second, real-time factors and
camera-to-command p95, and the per-round ratios of the second tree's CPU and real-time factor
to the first's.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

PYTHON = Path(__file__).resolve().parents[2] / ".venv" / "bin" / "python"
BENCHES = ("experiment", "processes")  # where a tree has its bench: today's, the baseline's
PLAY = ("import json; from {}.bench import play; figures = play(1, 0, {}, {!r}); "
        "figures.pop('result'); print(json.dumps(figures))")


def _tree(text: str) -> tuple[str, Path, str]:
    """``NAME=CLONE``: the name, the clone, and the package its bench is in."""
    name, sep, path = text.partition("=")
    bench = next((bench for bench in BENCHES if (Path(path) / bench / "bench.py").is_file()), None)
    if not sep or not name or bench is None:
        raise argparse.ArgumentTypeError("expected NAME=CLONE with CLONE/experiment/bench.py or "
                                         f"CLONE/processes/bench.py, got {text!r}")
    return name, Path(path).resolve(), bench


def _override(text: str) -> tuple[str, str]:
    """``NAME:KEY=VALUE``: the tree, and a ``cross launch --set`` override for its launches."""
    name, sep, item = text.partition(":")
    if not sep or not name or "=" not in item:
        raise argparse.ArgumentTypeError(f"expected NAME:KEY=VALUE, got {text!r}")
    return name, item


def _round(trees: list[tuple[str, Path, str]], scratch: Path, alone: bool, single_process: bool,
           sets: dict[str, list[str]]) -> dict[str, dict]:
    """One bench trial of every tree, started together (or, ``alone``, one after the other); each
    tree's figures."""
    if alone:
        return {name: figures for tree in trees
                for name, figures in _round([tree], scratch, False, single_process, sets).items()}
    running = []
    for name, path, bench in trees:
        tmp = scratch / name
        tmp.mkdir(exist_ok=True)
        env = dict(os.environ, PYTHONPATH=str(path), TMPDIR=str(tmp))
        errors = (tmp / "stderr").open("w+")
        play = [os.environ.get(f"PY_{name}", str(PYTHON)), "-c", PLAY.format(bench, single_process, sets.get(name, []))]
        running.append((name, errors, subprocess.Popen(play, cwd=path, env=env, text=True,
                                                       stdout=subprocess.PIPE, stderr=errors)))
    figures = {}
    for name, errors, proc in running:
        out, _ = proc.communicate()
        lines = out.strip().splitlines()
        errors.seek(0)
        last = errors.read().strip().splitlines()[-1:]
        errors.close()
        if proc.returncode != 0 or not lines:
            raise SystemExit(f"paired_launches: {name}'s bench trial failed (exit {proc.returncode}): {last}")
        played = json.loads(lines[-1])
        figures[name] = {"cpu_s_per_sim_s": played["cpu_s_per_sim_s"], "realtime_factor": played["realtime_factor"],
                         "p95_ms": played["camera_to_command_ms"]["p95"]}
    return figures


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rounds", type=int, default=4, help="pairs of launches, one after the other (default 4)")
    parser.add_argument("--alone", action="store_true", help="play the trees one after the other, not together")
    parser.add_argument("--single-process", action="store_true", help="the bench's single-process trial instead")
    parser.add_argument("--set", action="append", default=[], type=_override, metavar="NAME:KEY=VALUE",
                        help="a cross launch override for tree NAME's launches (repeatable), e.g. "
                             'current:run.process_per="robot"')
    parser.add_argument("trees", nargs=2, type=_tree, metavar="NAME=CLONE")
    args = parser.parse_args(argv)
    if args.rounds < 1:
        parser.error(f"--rounds: expected at least 1, got {args.rounds}")
    names = [name for name, *_ in args.trees]
    sets: dict[str, list[str]] = {}
    for name, item in args.set:
        if name not in names:
            parser.error(f"--set {name}:{item}: {name!r} is not one of the trees ({', '.join(names)})")
        sets.setdefault(name, []).append(item)
    (first, *_), (second, *_) = args.trees
    rounds = []
    with tempfile.TemporaryDirectory(prefix="paired-launches-") as scratch:
        for index in range(args.rounds):
            order = args.trees[::-1] if args.alone and index % 2 else args.trees
            figures = _round(order, Path(scratch), args.alone, args.single_process, sets)
            rounds.append(figures)
            print(json.dumps({"round": index, **figures}), flush=True)
    ratios = [round(r[second]["cpu_s_per_sim_s"] / r[first]["cpu_s_per_sim_s"], 3) for r in rounds]
    speeds = [round(r[second]["realtime_factor"] / r[first]["realtime_factor"], 3) for r in rounds]
    summary = {name: {figure: [r[name][figure] for r in rounds] for figure in rounds[0][name]} for name, *_ in args.trees}
    print(json.dumps({**summary, f"cpu_{second}_over_{first}": ratios, "median_ratio": round(statistics.median(ratios), 3),
                      f"realtime_{second}_over_{first}": speeds, "median_speed_ratio": round(statistics.median(speeds), 3)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
