"""The experiment runner: every trial on the Zenoh-distributed stack, launched through the manager.

An experiment is a grid of *cells* (scenario × perception profile × vision noise × case-base size ×
strategy) and the
same trials ``0 .. trials-1`` of the same seed in every cell, so the strategies meet the same
perturbed starts and the same sensor noise draws (paired). A cell's missing trials run in one
``cross launch`` of the compose file (lockstep, or ``--single-process``), whose forwarded bridge
result lines are read from the manager's stdout. Meanwhile the runner's own zenoh session hears
every robot's retrievals and the referee (:mod:`experiment.retrievals`), so each trial's record
carries the retrievals made in it, timed inside the running decision processes.

Each record is appended to ``OUT/trials.jsonl`` (fsynced) as its trial ends; a rerun skips the
trials already there, and a trial whose launch died before its result line is run again, never
counted twice (:class:`~experiment.results.TrialLog`). SIGINT/SIGTERM stop the launch
cleanly and keep what was written. The launch is told the runner is its parent
(``CROSS_MANAGER_PID``), so it stops by itself if the runner is killed.
"""

from __future__ import annotations

import contextlib
import json
import os
import queue
import signal
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from itertools import product
from pathlib import Path
from typing import Any, Callable, Iterator

import msgspec
import zenoh

from cross.config import SessionConfig, free_port
from cross.session import open_session
from cross.shutdown import Shutdown
from experiment import launch
from processes.strategies.playbook import SITUATIONS
from experiment.capture import append, captured
from experiment.casebase import shipped_size, write_situations
from experiment.results import TrialLog, TrialRecord, errors_of, trial_key
from experiment.retrievals import RetrievalLedger
from experiment.strategy_cells import parse_strategy, role_params_of, team_params_of
from experiment.throughput import Throughput
from sim_bridge.scenario import load_scenario

CASE_STRATEGIES = ("qcbr", "qcbr-paper", "metric")


# A result line waits this long for the retrievals of its last ticks still in flight over zenoh.
SETTLE_S = 0.5
STOP_WAIT_S = launch.STOP_WAIT_S


class Plan(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """What to run. ``casebase_sizes`` are minimum case counts (0: the playbook as shipped)."""

    compose: Path
    out: Path
    scenarios: list[str]
    strategies: list[str]
    trials: int
    seed: int = 1
    first_trial: int = 0  # the cells' trials are first_trial .. first_trial + trials - 1
    vision_noises: list[float] = msgspec.field(default_factory=lambda: [1.0])
    perceptions: list[str] = msgspec.field(default_factory=lambda: ["clean"])  # sim_bridge.perception
    # the blue robots' role parameters in every cell (ROLE.KEY=VALUE[:...]): a shared improvement
    roles: str = ""
    casebase_sizes: list[int] = msgspec.field(default_factory=lambda: [0])
    casebase_seed: int | None = None  # what seeds the distractors (None: ``seed``)
    single_process: bool = False
    jobs: int = 1  # launches at once, each heard by its own session of the runner
    capture: Path | None = None  # a situations file the scenes of the decisions are added to
    startup_s: float = 180.0  # a launch's allowance for start-up, beyond its trials' time
    trial_s: float = 300.0  # and per trial, before it is stopped and its trials run again
    attempts: int = 2  # passes over the grid, so trials of a failed launch get another go


@dataclass(frozen=True)
class Cell:
    scenario: str  # the scene's name, as the bridge reports it and the records keep it
    strategy: str
    vision_noise: float
    casebase_size: int  # the exact number of cases
    situations: Path | None  # the situations file, or None for the shipped playbook
    source: str = ""  # what the launch is told to play: a packaged name or a file (default: the name)
    perception: str = "clean"  # the simulator's perception profile
    roles: str = ""  # the plan's role parameters of every cell

    def label(self) -> str:
        shown = "" if self.perception == "clean" else f" perception={self.perception}"
        shown += f" roles={self.roles}" if self.roles else ""
        return (f"{self.scenario} {self.strategy} noise={self.vision_noise:g}{shown} "
                f"cases={self.casebase_size}")

    def key(self, seed: int, trial: int) -> tuple:
        """The key of this cell's trial ``trial`` (:func:`experiment.results.trial_key` of its record)."""
        return (self.scenario, self.strategy, self.vision_noise, self.casebase_size, self.perception, self.roles,
                seed, trial)


def cells(plan: Plan) -> list[Cell]:
    """The grid, strategies innermost so paired cells run close together. The reactive agent
    uses no case base: it runs at the smallest case-base size only."""
    bases = []
    for size in sorted(set(plan.casebase_sizes)):
        if size <= shipped_size():
            bases.append((shipped_size(), None))
        else:
            seed = plan.seed if plan.casebase_seed is None else plan.casebase_seed
            path, exact = write_situations(plan.out / "casebases", size, seed)
            bases.append((exact, path))
    bases = list(dict.fromkeys(bases))
    out = []
    for source, perception, noise, (i, (size, path)), strategy in product(
            plan.scenarios, plan.perceptions, plan.vision_noises, enumerate(bases), plan.strategies):
        case_based = parse_strategy(strategy)[0] in CASE_STRATEGIES
        if not case_based and i > 0:
            continue
        out.append(Cell(load_scenario(source).name, strategy, noise, size, path if case_based else None, source,
                        perception, plan.roles))
    return out


def missing_runs(log: TrialLog, cell: Cell, plan: Plan) -> list[range]:
    """The cell's trials not yet in the log, as contiguous ranges (one launch each)."""
    have = {trial_key(r) for r in log}
    todo = [t for t in trial_numbers(plan) if cell.key(plan.seed, t) not in have]
    runs: list[range] = []
    for t in todo:
        if runs and runs[-1].stop == t:
            runs[-1] = range(runs[-1].start, t + 1)
        else:
            runs.append(range(t, t + 1))
    return runs


def launch_sets(plan: Plan, cell: Cell, trials: range, record_dir: Path | None) -> list[str]:
    """The ``cross launch --set`` overrides that play ``trials`` of ``cell``."""
    sets = [
        f"sim.scenario={json.dumps(cell.source or cell.scenario)}", f"sim.seed={plan.seed}", f"sim.first_trial={trials.start}",
        f"trials={len(trials)}", f"sim.vision_noise={cell.vision_noise!r}", f"sim.perception={json.dumps(cell.perception)}",
        f"run.folder={json.dumps(str(plan.out / 'runs'))}",
    ]
    name, params = parse_strategy(cell.strategy)
    own, roles = role_params_of({**(parse_strategy(f"all:{cell.roles}")[1] if cell.roles else {}), **params})
    sets.append(f"blue.strategy={name}")
    sets += [f"blue.strategy_params.{key}={json.dumps(value)}" for key, value in own.items()]
    sets += [f"robots.blue.role_params.{role}.{key}={json.dumps(value)}"
             for role, values in roles.items() for key, value in values.items()]
    sets += [f"blue.{group}.{key}={json.dumps(value)}"
             for group, values in team_params_of(params).items() for key, value in values.items()]
    if cell.situations is not None:
        sets.append(f"blue.strategy_params.situations={json.dumps(str(cell.situations))}")
    if record_dir is not None:  # the launch's first trial only
        sets += [f"sim.record_dir={json.dumps(str(record_dir))}", "sim.record_trials=1"]
    return sets


def launch_args(plan: Plan, cell: Cell, trials: range, runner_endpoint: str, record_dir: Path | None) -> dict[str, Any]:
    """The keywords of :func:`experiment.launch.launch` (and of its ``launch_command``) that play
    ``trials`` of ``cell``, linked to the runner's session at ``runner_endpoint``: its parameters
    are :func:`check_cells`' to check, so the manager does not check them again."""
    return {"sets": launch_sets(plan, cell, trials, record_dir), "single_process": plan.single_process,
            "connect": [runner_endpoint], "checked": True}


def launch_command(plan: Plan, cell: Cell, trials: range, hub_port: int, runner_endpoint: str,
                   record_dir: Path | None) -> list[str]:
    """The ``cross launch`` of ``trials`` of ``cell``, its hub on ``hub_port``."""
    return launch.launch_command(plan.compose, f"tcp/127.0.0.1:{hub_port}",
                                 **launch_args(plan, cell, trials, runner_endpoint, record_dir))


def check_cells(plan: Plan, grid: list[Cell]) -> None:
    """ConfigError for the first cell whose launch a process would refuse: the manager's preflight
    of every launch, made once per cell before the grid starts (its launches differ only in their
    trials and recording, which the runner sets), so that no launch pays for it again."""
    from cross.compose import ComposeError, load
    from cross.config import ConfigError
    from cross.preflight import check_params

    single = ["run.single_process=true"] if plan.single_process else []
    for cell in grid:
        try:
            check_params(load(plan.compose, launch_sets(plan, cell, range(plan.trials), None) + single), plan.compose)
        except ComposeError as exc:
            raise ConfigError(f"{cell.label()}: {exc}") from None


def _lines(stream, inbox: "queue.SimpleQueue[str | None]") -> None:
    for line in stream:
        inbox.put(line)
    inbox.put(None)


def result_of(line: str, cell: Cell, seed: int) -> dict | None:
    """The bridge result in a line of the launch's stdout, if it is one of this cell's."""
    try:
        doc = json.loads(line)
    except ValueError:
        return None
    if not isinstance(doc, dict) or not {"trial", "outcome", "t_outcome_s"} <= doc.keys():
        return None
    if doc.get("scenario") != cell.scenario or doc.get("seed") != seed:
        return None
    return doc


class Runner:
    """Runs a :class:`Plan` into its output folder; ``on_trial(record)`` after each append."""

    def __init__(self, plan: Plan, shutdown: Shutdown, on_trial: Callable[[TrialRecord], None] = lambda r: None,
                 on_cell: Callable[[Cell], None] = lambda c: None, errors=sys.stderr) -> None:
        self.plan = plan
        self.shutdown = shutdown
        self.on_trial = on_trial
        self.on_cell = on_cell
        self.errors = errors
        self.grid = cells(plan)
        check_cells(plan, self.grid)
        self.log = TrialLog(plan.out)
        self._lock = threading.Lock()  # the log and the callbacks, for launches running at once
        self.throughput = Throughput(jobs=plan.jobs)

    def planned(self) -> int:
        return len(self.grid) * self.plan.trials

    def run(self) -> None:
        """Every missing trial of the grid (a few passes), until done or asked to stop; with
        ``jobs`` above 1, that many launches at a time, in grid order. :attr:`throughput` adds
        up what it cost."""
        self.throughput.start()
        with contextlib.ExitStack() as stack:
            stack.callback(self.throughput.stop)
            # One session per job: a launch's hub links to its job's session only, so the
            # retrievals each session hears are its launch's.
            listeners: "queue.SimpleQueue[tuple[zenoh.Session, str]]" = queue.SimpleQueue()
            for _ in range(self.plan.jobs):
                endpoint = f"tcp/127.0.0.1:{free_port()}"
                session = stack.enter_context(open_session(SessionConfig(mode="peer", listen=[endpoint], connect=[])))
                listeners.put((session, endpoint))
            for _ in range(self.plan.attempts):
                launches = [(cell, trials, record) for cell in self.grid for trials, record in self._launches(cell)]
                if self.plan.jobs == 1:
                    for job in launches:
                        self._job(listeners, *job)
                else:
                    with ThreadPoolExecutor(self.plan.jobs, thread_name_prefix="launch") as pool:
                        for future in [pool.submit(self._job, listeners, *job) for job in launches]:
                            future.result()
                if self.shutdown:
                    return

    def _job(self, listeners: "queue.SimpleQueue[tuple[zenoh.Session, str]]", cell: Cell, trials: range,
             record: Path | None) -> None:
        """One launch on a free session of the runner, unless a stop was asked for."""
        if self.shutdown:
            return
        session, endpoint = listeners.get()
        try:
            with self._lock:
                self.on_cell(cell)
            self._launch(session, endpoint, cell, trials, record)
        finally:
            listeners.put((session, endpoint))

    def _launches(self, cell: Cell) -> Iterator[tuple[range, Path | None]]:
        """The cell's launches; a scenario's first cell records the first trial it plays, for the
        replay picture (in the same launch: a launch of its own would pay a start-up for it)."""
        record = (next(c for c in self.grid if c.scenario == cell.scenario) == cell
                  and not any((self.plan.out / "recordings").glob(f"truth-{cell.scenario}-*")))
        for run in missing_runs(self.log, cell, self.plan):
            yield run, self.plan.out / "recordings" if record else None
            record = False

    def _launch(self, session, endpoint: str, cell: Cell, trials: range, record_dir: Path | None) -> None:
        """One launch of ``trials`` of ``cell``, linked to the runner's ``session`` (listening at
        ``endpoint``, so it hears the launch's retrievals from the first tick), its results
        written as their retrievals come in."""
        ledger = RetrievalLedger(trials=trials, capture=self.plan.capture is not None)
        subscribers = ledger.subscribe(session)
        env = {**os.environ, "CROSS_MANAGER_PID": str(os.getpid()), "PYTHONUNBUFFERED": "1"}
        (self.plan.out / "runs").mkdir(parents=True, exist_ok=True)
        deadline = time.monotonic() + self.plan.startup_s + self.plan.trial_s * len(trials)
        with open(self.plan.out / "runs" / "launches.log", "ab") as stderr:
            stderr.write(f"# {time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())} {cell.label()} "
                         f"trials {trials.start}..{trials.stop - 1}\n".encode())
            stderr.flush()
            try:
                with launch.launch(self.plan.compose, probe=False, stderr=stderr, env=env, stop_wait_s=STOP_WAIT_S,
                                   **launch_args(self.plan, cell, trials, endpoint, record_dir)) as running:
                    lines: "queue.SimpleQueue[str | None]" = queue.SimpleQueue()
                    self.shutdown.on_request(lambda: lines.put(""))  # an empty line: look at the stop request
                    reader = threading.Thread(target=_lines, args=(running.proc.stdout, lines), daemon=True)
                    reader.start()
                    try:
                        self._follow(lines, ledger, cell, trials, deadline)
                    finally:
                        running.stop(signal.SIGINT, STOP_WAIT_S)
                        reader.join(timeout=STOP_WAIT_S)
            finally:
                for sub in subscribers:
                    sub.undeclare()
        if running.proc.returncode not in (0, None) and not self.shutdown:
            print(f"error: {cell.label()}: cross launch exited with status {running.proc.returncode} "
                  f"(see {self.plan.out / 'runs'})", file=self.errors)

    def _follow(self, lines: "queue.SimpleQueue[str | None]", ledger: RetrievalLedger, cell: Cell, trials: range,
                deadline: float) -> None:
        """Read the launch's stdout lines until it ends, a stop is asked for or ``deadline``
        passes, writing each result as its retrievals settle."""
        pending: list[tuple[float, dict]] = []
        ended = False
        while not ended:
            if self.shutdown or time.monotonic() > deadline:
                if not self.shutdown:
                    print(f"error: {cell.label()}: launch over its time allowance, stopped; "
                          f"its missing trials run again", file=self.errors)
                return
            try:
                line = lines.get(timeout=0.1)
            except queue.Empty:
                line = ""
            if line is None:
                ended = True
            elif (doc := result_of(line, cell, self.plan.seed)) is not None and doc["trial"] in trials:
                pending.append((time.monotonic(), doc))
            ledger.drain()
            pending = self._settle(ledger, cell, pending, flush=ended)

    def _settle(self, ledger: RetrievalLedger, cell: Cell, pending: list[tuple[float, dict]],
                flush: bool) -> list[tuple[float, dict]]:
        """Write the results whose retrievals are all in; return the others."""
        now = time.monotonic()
        waiting = []
        for arrived, doc in pending:
            if flush or now - arrived >= SETTLE_S or ledger.has_started(doc["trial"] + 1):
                self._write(cell, doc, ledger)
            else:
                waiting.append((arrived, doc))
        return waiting

    def _write(self, cell: Cell, doc: dict, ledger: RetrievalLedger) -> None:

        record = TrialRecord(
            scenario=cell.scenario, strategy=cell.strategy, seed=self.plan.seed, trial=doc["trial"],
            outcome=doc["outcome"], t_outcome_s=doc["t_outcome_s"], vision_noise=cell.vision_noise,
            perception=cell.perception, roles=cell.roles,
            casebase_size=cell.casebase_size, single_process=self.plan.single_process,
            deadline_misses=doc.get("deadline_misses", 0), retrievals=ledger.take(doc["trial"]),
            errors=errors_of(doc))
        with self._lock:
            if self.log.append(record):
                self.throughput.count(record.t_outcome_s)
                self.on_trial(record)
                if self.plan.capture is not None:
                    append(self.plan.capture, captured(ledger.take_decisions(doc["trial"]), cell.scenario,
                                                       self.plan.seed, doc["trial"], cell.situations or SITUATIONS))


def done(log: TrialLog, cell: Cell, plan: Plan) -> int:
    """How many of the cell's trials are in the log."""
    wanted = trial_numbers(plan)
    return sum(trial_key(r) == cell.key(plan.seed, r.trial) and r.trial in wanted for r in log)


def trial_numbers(plan: Plan) -> range:
    """The trials every cell of ``plan`` plays."""
    return range(plan.first_trial, plan.first_trial + plan.trials)
