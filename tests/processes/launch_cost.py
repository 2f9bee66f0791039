"""Where an experiment launch's CPU goes: per process, per thread, start-up against play, as CPU
time read from ``/proc`` (not wall time: the machine is shared, and the CPU a process used is a
far steadier figure than how long it took).

    nice -n 10 .venv/bin/python tests/processes/launch_cost.py --out DIR \\
        [--trials 2] [--scenarios midfield] [--strategies qcbr] [--multi-process] [--profile]

runs ``python -m experiment --trials N --scenarios S --strategies Q --single-process --jobs 1
--seed 7 --no-plots --out OUT/run`` (without ``--single-process`` with ``--multi-process``: every
role a process of its own, counted by its role) and prints one JSON object:

- ``sim_s``: the simulated seconds of its trials (the sum of ``t_outcome_s``);
- ``cpu_s``: the CPU of the whole tree (``getrusage(RUSAGE_CHILDREN)``) and ``cpu_s_per_sim_s``;
- ``processes``: each process's CPU by what it runs (``runner``, ``manager``, ``bridge``, or a
  role: ``vision``, ...), and per thread (zenoh's runtime threads are named ``app-*``, ``rx-*``,
  ``tx-*``, ``net-*``, ...; Python's, among them zenoh-python's callback threads, ``python``);
- ``bridge_startup_cpu_s``: the bridge's CPU up to its first trial's first tick (imports, the
  session, the roles and the first world), and ``bridge_play_cpu_s`` what it used after.

``--profile`` also runs cProfile in the bridge process (through ``profile_hook/sitecustomize.py``
on its ``PYTHONPATH``) and writes ``OUT/bridge-<pid>.prof``; it slows Python code, so its CPU
figures are not comparable with those of a run without it.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
HOOK = Path(__file__).resolve().parent / "profile_hook"
TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")
POLL_S = 0.05
STARTED = "start-up: every robot answered"


def _cpu_of(stat_path: Path) -> tuple[str, float] | None:
    """(name, user + system seconds) of a ``/proc/.../stat`` file, or None once it is gone."""
    try:
        text = stat_path.read_text()
    except OSError:
        return None
    name = text[text.index("(") + 1:text.rindex(")")]
    fields = text[text.rindex(")") + 2:].split()
    return name, (int(fields[11]) + int(fields[12])) * TICK_S


def _children(pid: int) -> list[int]:
    try:
        return [int(c) for t in Path(f"/proc/{pid}/task").iterdir()
                for c in (t / "children").read_text().split()]
    except OSError:
        return []


def _tree(root: int) -> list[int]:
    out, todo = [], [root]
    while todo:
        pid = todo.pop()
        out.append(pid)
        todo += _children(pid)
    return out


def _kind(pid: int) -> str:
    try:
        argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return "?"
    text = b" ".join(argv).decode(errors="replace")
    for needle, kind in (("sim_bridge.bridge", "bridge"), ("cross.cli launch", "manager"), ("-m experiment", "runner")):
        if needle in text:
            return kind
    role = next((arg for arg in argv if arg.startswith(b"processes.")), None)
    return "other" if role is None else role.decode().removeprefix("processes.")


def _threads(pid: int) -> dict[int, tuple[str, float]]:
    try:
        tids = [int(t.name) for t in Path(f"/proc/{pid}/task").iterdir()]
    except OSError:
        return {}
    seen = {}
    for tid in tids:
        got = _cpu_of(Path(f"/proc/{pid}/task/{tid}/stat"))
        if got is not None:
            seen[tid] = got
    return seen


def _started(run_folder: Path) -> int:
    """How many launches' bridges have answered their first tick (one ``sim.log`` each)."""
    return sum(log.read_text(errors="replace").count(STARTED) for log in run_folder.glob("*/sim.log"))


class Ledger:
    """The CPU each thread of each process used between polls, by phase: ``play`` while a
    bridge that answered its first tick is running, ``fixed`` otherwise (process starts, imports,
    sessions, the first world, stopping)."""

    def __init__(self) -> None:
        self.kinds: dict[int, str] = {}
        self.seen: dict[tuple[int, int], float] = {}
        self.by_phase: dict[str, dict[tuple[str, str], float]] = {"play": {}, "fixed": {}}
        self.bridges: list[int] = []

    def poll(self, root: int, run_folder: Path) -> None:
        alive = _tree(root)
        for pid in alive:
            # read again at every poll: a child seen between fork and exec still has its parent's command line
            kind = _kind(pid)
            self.kinds[pid] = kind if kind != "?" else self.kinds.get(pid, "?")
            if self.kinds[pid] == "bridge" and pid not in self.bridges:
                self.bridges.append(pid)
        playing = any(pid in alive for pid in self.bridges) and _started(run_folder) >= len(self.bridges)
        phase = self.by_phase["play" if playing else "fixed"]
        for pid in alive:
            for tid, (name, cpu) in _threads(pid).items():
                delta = cpu - self.seen.get((pid, tid), 0.0)
                self.seen[(pid, tid)] = cpu
                key = (self.kinds[pid], name)
                phase[key] = phase.get(key, 0.0) + delta

    def report(self) -> dict:
        out = {}
        for phase, used in self.by_phase.items():
            kinds: dict[str, float] = {}
            for (kind, _), cpu in used.items():
                kinds[kind] = kinds.get(kind, 0.0) + cpu
            out[phase] = {"total": round(sum(kinds.values()), 2), **{k: round(v, 2) for k, v in kinds.items()},
                          "threads": {f"{k}/{n}": round(v, 2) for (k, n), v in sorted(used.items(), key=lambda kv: -kv[1])
                                      if v >= 0.01}}
        return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--trials", type=int, default=2)
    parser.add_argument("--scenarios", default="midfield")
    parser.add_argument("--strategies", default="qcbr")
    parser.add_argument("--multi-process", action="store_true", help="every role a process of its own")
    parser.add_argument("--profile", action="store_true")
    parser.add_argument("--root", type=Path, default=ROOT, help="the tree to run (default: this one), e.g. a "
                        "`git archive` of another commit, to compare two trees in one sitting")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    run = args.out / "run"
    root = args.root.resolve()
    env = {**os.environ, "PYTHONPATH": str(root)}
    if args.profile:
        env["PYTHONPATH"] = f"{HOOK}{os.pathsep}{root}"
        env["CROSS_PROFILE_DIR"] = str(args.out)
    command = [sys.executable, "-m", "experiment", "--trials", str(args.trials), "--scenarios", args.scenarios,
               "--strategies", args.strategies, *([] if args.multi_process else ["--single-process"]),
               "--jobs", "1", "--seed", "7", "--no-plots", "--out", str(run)]
    proc = subprocess.Popen(command, cwd=root, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    ledger = Ledger()
    while proc.poll() is None:
        ledger.poll(proc.pid, run / "runs")
        time.sleep(POLL_S)
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = usage.ru_utime + usage.ru_stime
    records = [json.loads(line) for line in (run / "trials.jsonl").read_text().splitlines()] \
        if (run / "trials.jsonl").exists() else []
    sim_s = sum(r["t_outcome_s"] for r in records)
    phases = ledger.report()
    print(json.dumps({
        "returncode": proc.returncode, "trials": len(records), "launches": len(ledger.bridges),
        "sim_s": round(sim_s, 2), "outcomes": [(r["trial"], r["outcome"], r["t_outcome_s"]) for r in records],
        "cpu_s": round(cpu, 2), "cpu_s_per_sim_s": round(cpu / sim_s, 4) if sim_s else None,
        "play_cpu_s_per_sim_s": round(phases["play"]["total"] / sim_s, 4) if sim_s else None,
        **phases,
    }))
    if proc.returncode:
        print(proc.stderr.read()[-2000:], file=sys.stderr)
    return proc.returncode


if __name__ == "__main__":
    raise SystemExit(main())
