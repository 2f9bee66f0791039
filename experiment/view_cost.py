"""What ``cross view`` costs, as one JSON line: ``python -m experiment.view_cost --json``.

Two figures (docs/view.md), each with one headless Chromium showing the page:

- **realtime**: a realtime match that plays on (``trials=0``, the roles inside the simulator's
  process); after ``--warmup-s``, the viewer's CPU time over ``--window-s`` of wall time, as a
  percentage of one core (target <= 5), and the browser's beside it;
- **lockstep**: the same seeded lockstep launch (``--trials``, single-process) played twice, alone
  and with the viewer and a browser; the CPU seconds per simulated second of the launch alone,
  of the launch with the viewer (the launch's own part grows: the simulator keeps and sends the
  view stream, at most 20 snapshots a second), and the percentage added (target <= 5), with and
  without the browser.

Each figure with a viewer also lists ``viewer_sources``: what the viewer read, in order; it
should end in ``"stream"`` (the simulator's view stream). Before it, ``"messages"`` means the
viewer read every message until the simulator's first snapshot came, and ``"none"`` that it
rested until the browser's page connected (docs/view.md, "Which the viewer reads").

CPU time is read from ``/proc/<pid>/stat`` (user + system, every thread) of the viewer, the
browser and the launch, each with all its descendants (:class:`TreeCpu`), sampled every half second.
Take it on a quiet machine: other work changes the figures. Needs Chromium (``make test-tools``).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from contextlib import ExitStack, contextmanager
from pathlib import Path

from cross.config import free_port
from experiment.launch import launch, stop_process

ROOT = Path(__file__).resolve().parents[1]
_TICKS_PER_S = os.sysconf("SC_CLK_TCK")


def _processes() -> dict[int, tuple[int, float]]:
    """Every live process: pid -> (parent pid, user + system CPU seconds of all its threads)."""
    found = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue  # it ended meanwhile
            # the fields after the name: state ppid pgrp ... utime (11th) stime (12th)
            found[int(entry.name)] = (int(fields[1]), (int(fields[11]) + int(fields[12])) / _TICKS_PER_S)
    return found


class TreeCpu:
    """The CPU seconds of a process and all its descendants (the manager's children each have a
    session of their own, so no process group holds them all), by sampling: a process counts with
    the last value seen of it, so one that ends between two samples loses at most one period."""

    def __init__(self, root: int) -> None:
        self.root = root
        self.seen: dict[int, float] = {}

    def sample(self) -> float:
        procs = _processes()
        children: dict[int, list[int]] = {}
        for pid, (ppid, _) in procs.items():
            children.setdefault(ppid, []).append(pid)
        todo = [self.root] if self.root in procs else []
        while todo:
            pid = todo.pop()
            self.seen[pid] = procs[pid][1]
            todo += children.get(pid, [])
        return sum(self.seen.values())


@contextmanager
def _stopped_at_exit(proc: subprocess.Popen):
    try:
        yield proc
    finally:
        stop_process(proc, signal.SIGTERM, 10.0, whole_group=True)


def _viewer_and_browser(stack: ExitStack, hub: str, profile: str) -> tuple[subprocess.Popen, subprocess.Popen]:
    """``cross view`` on ``hub`` (its stderr in ``<profile>-view.log``) and a headless Chromium
    showing it, both stopped with ``stack``."""
    port = free_port()
    log = stack.enter_context(open(f"{profile}-view.log", "w"))
    view = stack.enter_context(_stopped_at_exit(subprocess.Popen(
        [sys.executable, "-m", "cross.cli", "view", "--listen", f"127.0.0.1:{port}", "--zenoh-connect", hub],
        stdout=subprocess.PIPE, stderr=log, text=True, start_new_session=True)))
    if not view.stdout.readline().startswith("view: "):
        raise SystemExit(f"error: cross view did not start (exit {view.poll()})")
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        raise SystemExit("error: chromium is not installed (make test-tools installs it)")
    browser = stack.enter_context(_stopped_at_exit(subprocess.Popen(
        [chromium, "--headless=new", "--disable-gpu", "--no-sandbox", "--no-first-run", f"--user-data-dir={profile}",
         "--window-size=1320,680", f"http://127.0.0.1:{port}/"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)))
    return view, browser


def viewer_sources(profile: str) -> list[str]:
    """The sources the viewer read, in order (its ``view: source ...`` lines: ``stream`` is the
    simulator's view stream, ``messages`` every message, docs/view.md)."""
    lines = Path(f"{profile}-view.log").read_text().splitlines()
    return [line.split(" ", 2)[2] for line in lines if line.startswith("view: source ")]


def realtime(warmup_s: float, window_s: float, folder: str) -> dict:
    sets = ["trials=0", "run.mode=realtime", f'run.folder="{folder}/runs"']
    with launch(ROOT / "compose" / "match.toml", sets, single_process=True,
                stop_signal=signal.SIGTERM) as match, ExitStack() as stack:
        view, browser = _viewer_and_browser(stack, match.hub, f"{folder}/chromium-rt")
        time.sleep(warmup_s)
        trees = [TreeCpu(p.pid) for p in (view, browser, match.proc)]
        began, at_start = time.monotonic(), [tree.sample() for tree in trees]
        time.sleep(window_s)
        wall = time.monotonic() - began
        view_s, browser_s, launch_s = (tree.sample() - s for tree, s in zip(trees, at_start))
    return {"window_s": round(wall, 2), "viewer_pct_of_core": round(100 * view_s / wall, 2),
            "browser_pct_of_core": round(100 * browser_s / wall, 2),
            "launch_pct_of_cores": round(100 * launch_s / wall, 2), "target_viewer_pct": 5.0,
            "viewer_sources": viewer_sources(f"{folder}/chromium-rt")}


def _lockstep_run(trials: int, folder: str, with_view: bool) -> dict:
    sets = [f"trials={trials}", "sim.seed=1", f'run.folder="{folder}/runs"']
    with launch(ROOT / "compose" / "match.toml", sets, single_process=True) as match, ExitStack() as stack:
        procs = [match.proc, *(_viewer_and_browser(stack, match.hub, f"{folder}/chromium-ls") if with_view else ())]
        trees = [TreeCpu(p.pid) for p in procs]
        while match.proc.poll() is None:
            for tree in trees:
                tree.sample()
            time.sleep(0.5)
        finished = match.finish(timeout_s=3600)
        launch_s, view_s, browser_s = ([sum(t.seen.values()) for t in trees] + [0.0, 0.0])[:3]
    sim_s = sum(float(r.get("t_outcome_s", 0.0)) for r in finished.results)
    sources = {"viewer_sources": viewer_sources(f"{folder}/chromium-ls")} if with_view else {}
    return {"trials": len(finished.results), "sim_s": round(sim_s, 2), "wall_s": round(finished.wall_s, 2),
            "launch_cpu_s": round(launch_s, 2), "viewer_cpu_s": round(view_s, 2), "browser_cpu_s": round(browser_s, 2),
            **sources}


def lockstep(trials: int, folder: str) -> dict:
    alone, watched = _lockstep_run(trials, folder, False), _lockstep_run(trials, folder, True)
    per = lambda run, *parts: sum(run[p] for p in parts) / run["sim_s"] if run["sim_s"] else None  # noqa: E731
    base = per(alone, "launch_cpu_s")
    with_view = per(watched, "launch_cpu_s", "viewer_cpu_s")
    with_browser = per(watched, "launch_cpu_s", "viewer_cpu_s", "browser_cpu_s")
    return {"alone": alone, "with_view": watched,
            "cpu_s_per_sim_s_alone": base and round(base, 4), "cpu_s_per_sim_s_with_view": with_view and round(with_view, 4),
            "added_pct": base and round(100 * (with_view - base) / base, 2),
            "added_pct_with_browser": base and round(100 * (with_browser - base) / base, 2), "target_added_pct": 5.0}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiment.view_cost", description=__doc__.splitlines()[0])
    p.add_argument("--json", action="store_true", help="one line of JSON (default: indented)")
    p.add_argument("--warmup-s", type=float, default=15.0)
    p.add_argument("--window-s", type=float, default=60.0)
    p.add_argument("--trials", type=int, default=3, help="lockstep trials per run (seed 1)")
    p.add_argument("--only", choices=["realtime", "lockstep"], help="take one figure only")
    args = p.parse_args(argv)
    if args.warmup_s < 0 or args.window_s <= 0 or args.trials < 1:
        print("error: --warmup-s >= 0, --window-s > 0 and --trials >= 1", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory(prefix="view-cost-") as folder:
        result = {"load_average_before": os.getloadavg()[0]}
        if args.only in (None, "realtime"):
            result["realtime"] = realtime(args.warmup_s, args.window_s, folder)
        if args.only in (None, "lockstep"):
            result["lockstep"] = lockstep(args.trials, folder)
        result["load_average_after"] = os.getloadavg()[0]
    print(json.dumps(result) if args.json else json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
