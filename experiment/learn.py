"""``cross experiment --learn N``: case bases that learn from play, then evaluated frozen.

Training. Each case-based strategy of the plan is a *stream*: its robots play ``N`` training trials
of the training scenes on the training seed, in *chunks* of ``every`` trials, one launch per chunk,
the scenes taking turns (chunk ``c`` plays scene ``c mod scenes``, the next ``every`` trials of
that scene). Every blue robot's decision role learns into its own case-base file in the stream's
``live/`` folder (docs/learning-in-play.md), so a chunk starts from what the chunks before it
learned. After a chunk the folder is copied to ``snapshots/<trials done>/`` (a new folder renamed
into place, so a snapshot is whole or absent). Streams run at once, up to ``jobs``.

Resuming. A stream goes on from its newest snapshot: ``live/`` is restored from it and the chunk
that was under way is played again from its start, its partial trials thrown away, so no training
trial is counted twice and every snapshot is what exactly its trials taught.

Evaluation. The start (no learning) and every ``eval_every``-th snapshot, and the last, are then
played *frozen* (the robots read their snapshot and learn nothing) as ordinary strategy cells of
the evaluation plan: its seed (held out: never a training seed) and its trials, paired across
strategies by the usual report. Strategies without a case base (the reactive agent) are not
trained and are evaluated as they are, for reference.
"""

from __future__ import annotations

import json
import os
import shutil
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import msgspec

from experiment.results import load_records
from experiment.run import CASE_STRATEGIES, Plan, Runner
from experiment.strategy_cells import parse_strategy
from experiment.throughput import Throughput

#: The seed of the training trials; the evaluation's (``--seed``, 1 by default) must differ.
TRAINING_SEED = 7


class LearnPlan(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """``evaluation`` is the plan the snapshots are evaluated with (its strategies are the streams,
    its scenarios the training scenes); ``trials`` training trials per stream."""

    evaluation: Plan
    trials: int
    every: int = 50
    eval_every: int = 0  # evaluate every this many training trials (0: the start and the end only)
    seed: int = TRAINING_SEED


@dataclass(frozen=True)
class Chunk:
    index: int
    scenario: str
    trials: range  # of the training seed


def schedule(scenes: list[str], trials: int, every: int) -> list[tuple[Chunk, int]]:
    """The chunks of a stream and the training trials done after each: scenes in turn, each
    scene's trials numbered on from its own last ones."""
    out: list[tuple[Chunk, int]] = []
    played = {s: 0 for s in scenes}
    done = 0
    while done < trials:
        scene = scenes[len(out) % len(scenes)]
        size = min(every, trials - done)
        out.append((Chunk(len(out), scene, range(played[scene], played[scene] + size)), done + size))
        played[scene] += size
        done += size
    return out


def learning_cell(strategy: str, folder: Path, frozen: bool) -> str:
    """The strategy cell whose blue robots learn into (or, ``frozen``, only read) ``folder``."""
    return f"{strategy}:learning.folder={json.dumps(str(folder))}:learning.frozen={str(frozen).lower()}"


def unlearned(strategy: str) -> str:
    """The strategy cell without its learning parameters: what a stream starts from."""
    return ":".join(part for part in strategy.split(":") if not part.startswith("learning."))


def stream_folder(out: Path, strategy: str) -> Path:
    return out / "learn" / strategy.replace(":", "+").replace("/", "_")


class Stream:
    """One strategy's training: its chunks, snapshots and resumption (see the module docstring)."""

    def __init__(self, plan: LearnPlan, strategy: str, shutdown, on_chunk: Callable[[str], None]) -> None:
        self.plan, self.strategy, self.shutdown, self.on_chunk = plan, strategy, shutdown, on_chunk
        self.folder = stream_folder(plan.evaluation.out, strategy)
        self.live = self.folder / "live"
        self.chunks = schedule(plan.evaluation.scenarios, plan.trials, plan.every)
        self.played_s: list[float] = []  # simulated seconds of each training trial this run played

    def snapshot(self, done: int) -> Path:
        return self.folder / "snapshots" / f"{done:06d}"

    def snapshots(self) -> list[int]:
        """Training trials of every whole snapshot, in order."""
        root = self.folder / "snapshots"
        return sorted(int(p.name) for p in root.iterdir() if p.name.isdigit()) if root.is_dir() else []

    def run(self) -> None:
        done = self.snapshots()
        start = done[-1] if done else 0
        self._restore(start)
        for chunk, after in self.chunks:
            if after <= start:
                continue
            if self.shutdown:
                return
            self.on_chunk(f"{self.strategy}: training chunk {chunk.index + 1}/{len(self.chunks)} ({chunk.scenario})")
            if not self._play(chunk):
                if not self.shutdown:
                    self.on_chunk(f"{self.strategy}: training chunk {chunk.index + 1} did not finish; "
                                  "run the same command again to play it from its start")
                return
            self._take_snapshot(after)
            self._ledger(chunk, after)
            self.played_s += [r.t_outcome_s for r in load_records(self.folder / "chunks" / f"{chunk.index:05d}")]

    def _restore(self, done: int) -> None:
        if self.live.exists():
            shutil.rmtree(self.live)
        if done:
            shutil.copytree(self.snapshot(done), self.live)
        else:
            self.live.mkdir(parents=True)

    def _play(self, chunk: Chunk) -> bool:
        ev = self.plan.evaluation
        out = self.folder / "chunks" / f"{chunk.index:05d}"
        if out.exists():
            shutil.rmtree(out)  # a chunk cut short: its trials taught a live/ that was thrown away
        chunk_plan = msgspec.structs.replace(
            ev, out=out, scenarios=[chunk.scenario], strategies=[learning_cell(self.strategy, self.live, False)],
            trials=len(chunk.trials), first_trial=chunk.trials.start, seed=self.plan.seed, jobs=1, capture=None,
            attempts=1, casebase_seed=ev.seed if ev.casebase_seed is None else ev.casebase_seed)  # the start's distractors
        Runner(chunk_plan, self.shutdown).run()
        return not self.shutdown and len(load_records(out)) == len(chunk.trials)

    def _take_snapshot(self, done: int) -> None:
        final = self.snapshot(done)
        partial = final.with_name(final.name + ".partial")
        if partial.exists():
            shutil.rmtree(partial)
        shutil.copytree(self.live, partial)
        _fsync_tree(partial)
        os.replace(partial, final)

    def _ledger(self, chunk: Chunk, done: int) -> None:
        records = load_records(self.folder / "chunks" / f"{chunk.index:05d}")
        line = {"chunk": chunk.index, "scenario": chunk.scenario, "first_trial": chunk.trials.start,
                "trials": len(records), "goals": sum(r.outcome == "goal" for r in records), "done": done}
        with open(self.folder / "training.jsonl", "a") as f:
            f.write(json.dumps(line) + "\n")
            f.flush()
            os.fsync(f.fileno())


def _fsync_tree(folder: Path) -> None:
    for path in folder.iterdir():
        with open(path, "rb") as f:
            os.fsync(f.fileno())


def evaluated(plan: LearnPlan, stream: Stream) -> list[int]:
    """The training-trial counts whose snapshots are evaluated: the start, every ``eval_every``-th
    and the last."""
    have = stream.snapshots()
    points = {0, *(d for d in have if plan.eval_every and d % plan.eval_every == 0)}
    if have:
        points.add(have[-1])
    return sorted(points)


def evaluation_cells(plan: LearnPlan, streams: list[Stream]) -> dict[str, tuple[str, int]]:
    """Each evaluation cell's strategy string, with its stream and training trials."""
    cells = {}
    for stream in streams:
        for done in evaluated(plan, stream):
            cell = unlearned(stream.strategy) if done == 0 else learning_cell(stream.strategy, stream.snapshot(done), True)
            cells[cell] = (stream.strategy, done)
    return cells


def run(plan: LearnPlan, shutdown, on_chunk: Callable[[str], None] = print) -> tuple[Runner, Learned]:
    """Train every stream (up to ``jobs`` at once), then evaluate; returns the evaluation's runner
    and what the report needs."""
    streams = [Stream(plan, s, shutdown, on_chunk) for s in plan.evaluation.strategies
               if parse_strategy(s)[0] in CASE_STRATEGIES]
    lock = threading.Lock()

    def said(text: str) -> None:
        with lock:
            on_chunk(text)

    for s in streams:
        s.on_chunk = said
    jobs = max(1, min(plan.evaluation.jobs, len(streams)))
    training = Throughput(jobs=jobs)
    training.start()
    with ThreadPoolExecutor(jobs, thread_name_prefix="stream") as pool:
        for future in [pool.submit(s.run) for s in streams]:
            future.result()
    training.stop()
    for t in (t for s in streams for t in s.played_s):
        training.count(t)
    cells = evaluation_cells(plan, streams)
    others = [s for s in plan.evaluation.strategies if parse_strategy(s)[0] not in CASE_STRATEGIES]
    runner = Runner(msgspec.structs.replace(plan.evaluation, strategies=list(cells) + others), shutdown)
    if not shutdown:
        runner.run()
    return runner, Learned(cells, {s.strategy: s.folder for s in streams}, training)


@dataclass(frozen=True)
class Learned:
    """A learning run for its report: each evaluation cell's stream and training trials, each
    stream's folder, and what the training trials this run played cost (the streams at once)."""

    cells: dict[str, tuple[str, int]]
    folders: dict[str, Path]
    training: Throughput
