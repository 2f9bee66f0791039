"""``python -m experiment bench [--json]``: how fast a whole match runs, and how late its commands are.

One seeded trial of ``compose/match.toml`` (the simulator, two blue attackers, the red goalkeeper
and defender: 24 roles, lockstep) is played through ``cross launch`` three times in the same run
(:data:`LAYOUTS`): every role in its own process; each robot's roles in one process of its own
(``run.process_per = "robot"``); then ``--single-process``. A probe session on the launch's hub
hears every clock beat, camera frame and command:

- ``multi_process_realtime_factor``, ``robot_process_realtime_factor``,
  ``single_process_realtime_factor``: simulated seconds per wall-clock second, from the first beat
  after start-up (tick 1) to the last one;
- ``camera_to_command_ms``: per robot and tick, from the bridge's stamp on the camera frame to the
  control role's stamp on the command for the same tick (p50, p95, max), of every role in its own
  process, and ``robot_process_camera_to_command_ms`` and ``single_process_camera_to_command_ms``;
- ``launch_s``: wall time of each launch, split into start-up (until tick 1), play and stop (last
  beat until the manager exited);
- ``cpu_s_per_sim_s``: CPU seconds that the launch's processes (manager, bridge, roles) used per
  simulated second while playing, read from ``/proc``; ``cpu_bound_realtime_factor`` is what
  that CPU would allow on this machine's cores if nothing else ran (an upper bound: it ignores
  the waits of the lockstep chain).

- ``trials_per_hour`` (and ``throughput``: trials, wall and CPU seconds, CPU-s per simulated
  second): the experiment runner on a small fixed grid (:data:`THROUGHPUT_GRID`), single-process,
  as many launches at once as the machine has cores, wall clock from its start to its end
  (:mod:`experiment.throughput`).

The figures of one run are comparable with each other; the load average is printed beside them
because the two cores are shared, and on a loaded machine the CPU figures are the steadier ones.
``python`` names the interpreter that played them (its version and executable): the same code
runs about a tenth faster on an optimised build (docs/performance.md, "The interpreter").
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import queue
import statistics
import signal
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from cross import keys
from cross.codec import Decoder
from cross.messages import Camera, Clock, Command
from experiment.launch import Launch, launch

MATCH = Path(__file__).resolve().parent.parent / "compose" / "match.toml"
_LAUNCH_TIMEOUT_S = 600.0
_COMMANDS = keys.data_pattern(role="control", topic="command")
# Often enough that a single-process trial, which can play in under half a second, gives several.
_CPU_SAMPLE_S = 0.05
_CLOCK_TICKS_PER_S = os.sysconf("SC_CLK_TCK")
_CAMERAS = keys.sim_pattern(sensor="camera")
# The runner's trials per hour are measured on this grid: two launches of four trials, paired.
THROUGHPUT_GRID = {"scenarios": ["midfield"], "strategies": ["qcbr", "reactive"], "trials": 4}


@dataclass
class _Heard:
    """What the probe heard of one launch, in arrival order."""

    beats: list[tuple[float, Clock]] = field(default_factory=list)
    cpu: list[tuple[float, float]] = field(default_factory=list)  # (sim time, launch CPU seconds)
    camera_ns: dict[tuple[str, int], int] = field(default_factory=dict)  # (robot, tick) -> stamp
    latencies_ms: list[float] = field(default_factory=list)
    answered: set[tuple[str, int]] = field(default_factory=set)

    def take(self, arrived: float, sample: zenoh.Sample, decoder: Decoder) -> None:
        key = str(sample.key_expr)
        parts = key.split("/")
        payload, encoding = sample.payload.to_bytes(), str(sample.encoding)
        if key == keys.SIM_CLOCK:
            clock = decoder.decode(key, payload, Clock, encoding)
            if clock is not None:
                self.beats.append((arrived, clock))
        elif parts[1] == "sim":
            camera = decoder.decode(key, payload, Camera, encoding)
            # The bridge re-publishes the first tick during start-up: the first frame counts.
            if camera is not None:
                self.camera_ns.setdefault((f"{parts[2]}/{parts[3]}", camera.tick), camera.stamp_ns)
        else:
            command = decoder.decode(key, payload, Command, encoding)
            robot = f"{parts[1]}/{parts[2]}"
            if command is None or (robot, command.tick) in self.answered:
                return
            seen = self.camera_ns.get((robot, command.tick))
            if seen is not None and command.tick >= 1:
                self.answered.add((robot, command.tick))
                self.latencies_ms.append((command.stamp_ns - seen) / 1e6)


def tree_cpu_s(root: int) -> float:
    """User and system CPU seconds of ``root`` and of every live process descended from it."""
    parents, cpu = {}, {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:  # exited meanwhile
            continue
        fields = text[text.rindex(")") + 2:].split()  # after "pid (comm) "
        pid = int(stat.parent.name)
        parents[pid] = int(fields[1])
        cpu[pid] = (int(fields[11]) + int(fields[12])) / _CLOCK_TICKS_PER_S
    children: dict[int, list[int]] = {}
    for pid, parent in parents.items():
        children.setdefault(parent, []).append(pid)
    total, todo = 0.0, [root]
    while todo:
        pid = todo.pop()
        total += cpu.get(pid, 0.0)
        todo.extend(children.get(pid, ()))
    return total


def _percentiles(values: list[float]) -> dict[str, float]:
    if not values:
        return {"p50": float("nan"), "p95": float("nan"), "max": float("nan"), "count": 0}
    ordered = sorted(values)
    p95 = ordered[min(len(ordered) - 1, int(round(0.95 * (len(ordered) - 1))))]
    return {"p50": round(statistics.median(ordered), 2), "p95": round(p95, 2),
            "max": round(ordered[-1], 2), "count": len(ordered)}


def play(seed: int, trial: int, single_process: bool, sets: Sequence[str] = (), compose: Path = MATCH,
         credentials: str = "", over_tls: bool = False, latency: bool = True) -> dict:
    """One launch of ``compose`` playing trial ``trial`` of ``seed`` (with the ``cross launch --set``
    overrides ``sets``); its figures. With ``latency`` the probe hears every robot's camera and
    command, for the camera-to-command latency, and the launch sends the probe both every tick (over
    zenoh, encoded, even from a single process); without it, the clock alone."""
    sets = ["trials=1", f"sim.seed={seed}", f"sim.first_trial={trial}",
            f'run.folder="{os.environ.get("TMPDIR", "/tmp")}/processes-bench"', *sets]
    inbox: queue.SimpleQueue = queue.SimpleQueue()
    heard, decoder = _Heard(), Decoder()
    with tempfile.TemporaryFile("w+") as errors, \
            launch(compose, sets, single_process=single_process, stderr=errors, stop_signal=signal.SIGTERM,
                   credentials=credentials, over_tls=over_tls) as match:
        subscribers = [match.session.declare_subscriber(expr, lambda s: inbox.put((time.monotonic(), s)))
                       for expr in ((keys.SIM_CLOCK, _CAMERAS, _COMMANDS) if latency else (keys.SIM_CLOCK,))]
        _listen(match, heard, inbox, decoder)
        for subscriber in subscribers:
            subscriber.undeclare()
        while not inbox.empty():
            heard.take(*inbox.get_nowait(), decoder)
        finished = match.finish(0.0)
        ended = time.monotonic()
        playing = [(at, clock) for at, clock in heard.beats if clock.tick >= 1]
        if finished.returncode != 0 or len(finished.results) != 1 or len(playing) < 2 or len(heard.cpu) < 2:
            errors.seek(0)
            raise RuntimeError(f"launch {' '.join(match.command)} failed: exit {finished.returncode}, "
                               f"results {finished.results}, stderr ends: {errors.read().splitlines()[-5:]}")
    (first_at, first), (last_at, last) = playing[0], playing[-1]
    (sim_from, cpu_from), (sim_to, cpu_to) = heard.cpu[0], heard.cpu[-1]
    cpu_per_sim = (cpu_to - cpu_from) / (sim_to - sim_from)
    return {
        "cpu_s_per_sim_s": round(cpu_per_sim, 3),
        "cpu_bound_realtime_factor": round((os.cpu_count() or 1) / cpu_per_sim, 1),
        "realtime_factor": round((last.sim_time_s - first.sim_time_s) / (last_at - first_at), 2),
        "camera_to_command_ms": _percentiles(heard.latencies_ms),
        "launch_s": {"startup": round(first_at - match.started, 2), "play": round(last_at - first_at, 2),
                     "stop": round(ended - last_at, 2), "total": round(ended - match.started, 2)},
        "result": finished.results[0],
    }


def _listen(match: Launch, heard: _Heard, inbox: queue.SimpleQueue, decoder: Decoder) -> None:
    """Take in what the probe hears until the launch ends (or overruns), sampling the launch's
    CPU while it plays."""
    next_cpu_sample = match.started
    while not match.ended and time.monotonic() - match.started < _LAUNCH_TIMEOUT_S:
        try:
            heard.take(*inbox.get(timeout=0.1), decoder)
        except queue.Empty:
            continue
        if heard.beats and heard.beats[-1][1].tick >= 1 and time.monotonic() >= next_cpu_sample:
            heard.cpu.append((heard.beats[-1][1].sim_time_s, tree_cpu_s(match.proc.pid)))
            next_cpu_sample = time.monotonic() + _CPU_SAMPLE_S


def trials_per_hour(seed: int, compose: Path = MATCH, grid: dict | None = None) -> dict:
    """The experiment runner's throughput on ``grid`` (default :data:`THROUGHPUT_GRID`: scenarios,
    strategies, trials), single-process, one launch per core at once, in a folder of its own that
    is removed afterwards."""
    from cross.shutdown import Shutdown
    from experiment.run import Plan, Runner

    with tempfile.TemporaryDirectory(prefix="experiment-bench-") as out:
        plan = Plan(compose=compose, out=Path(out), seed=seed, single_process=True, jobs=os.cpu_count() or 1,
                    **(THROUGHPUT_GRID if grid is None else grid))
        runner = Runner(plan, Shutdown())
        runner.run()
    if runner.throughput.trials != runner.planned():
        raise RuntimeError(f"the throughput grid wrote {runner.throughput.trials} of {runner.planned()} trials")
    return runner.throughput.figures()


#: The launch layouts the bench plays, in order: whether single-process, and their overrides.
LAYOUTS = {"multi_process": (False, ()), "robot_process": (False, ('run.process_per="robot"',)),
           "single_process": (True, ())}


def bench(seed: int, trial: int, sets: Sequence[str] = ()) -> dict:
    """Every layout on the same seeded trial, one after the other, then the throughput grid."""
    played = {name: play(seed, trial, single, [*layout_sets, *sets]) for name, (single, layout_sets) in LAYOUTS.items()}
    multi = played["multi_process"]
    throughput = trials_per_hour(seed)
    return {
        "trials_per_hour": throughput["trials_per_hour"],
        "throughput": throughput,
        **{f"{name}_realtime_factor": figures["realtime_factor"] for name, figures in played.items()},
        "camera_to_command_ms": multi["camera_to_command_ms"],
        **{f"{name}_camera_to_command_ms": figures["camera_to_command_ms"]
           for name, figures in played.items() if name != "multi_process"},
        **{what: {name: figures[what] for name, figures in played.items()}
           for what in ("launch_s", "cpu_s_per_sim_s", "cpu_bound_realtime_factor")},
        "same_outcome": len({(f["result"]["outcome"], f["result"]["t_outcome_s"]) for f in played.values()}) == 1,
        "trial": {k: multi["result"][k] for k in ("scenario", "seed", "trial", "outcome", "t_outcome_s")},
        "sets": list(sets),
        **machine(),
    }


def machine() -> dict:
    """What the figures were taken on: the load average, the cores, the interpreter."""
    return {"load_average": [round(x, 2) for x in os.getloadavg()], "cpus": os.cpu_count(),
            "python": f"{platform.python_version()} {os.path.realpath(sys.executable)}"}


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m experiment bench``."""
    p = argparse.ArgumentParser(prog="python -m experiment bench",
                                description="Match speed in each layout, camera-to-command latency, trials per hour.")
    p.add_argument("--json", action="store_true", help="one line of JSON")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--trial", type=int, default=0)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="a cross launch override for every launch (not the throughput grid), "
                        "e.g. zenoh.node_mode=client")
    args = p.parse_args(argv)
    figures = bench(args.seed, args.trial, args.set)
    print(json.dumps(figures) if args.json else json.dumps(figures, indent=2))
    return 0
