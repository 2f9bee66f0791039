"""A learning robot's case base survives SIGKILL: a real ``cross launch`` of compose/match.toml
(every role its own process, lockstep) whose blue decision processes are killed again and again
while they learn and share what they learn; the manager restarts each, and the new process goes
on from its robot's file."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from experiment.launch import launch
from process_tools import alive
from processes.learning import casebase_path
from qcbr.casebase_io import load_learned, save_learned
from qcbr.cases import CaseBase
from qcbr.learned import learned

COMPOSE = Path(__file__).resolve().parents[2] / "compose" / "match.toml"
TRIALS = 12  # long enough for the kills below however fast the machine plays
KILLS = 20  # the durability target of issue 15


def decision_pid(manager: int, robot: int) -> int | None:
    """The pid of blue robot ``robot``'s decision process, a child of the launch's ``manager``."""
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            argv = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        if ppid == manager and b"processes.decision" in argv and argv[argv.index(b"--robot") + 1] == str(robot).encode() \
                and argv[argv.index(b"--team") + 1] == b"blue":
            return int(entry.name)
    return None


def read_bases(folder: Path, seen: dict[int, list]) -> None:
    """Read each robot's file (it must always be whole) and note its step and retained ids."""
    for robot in (1, 2):
        base = load_learned(str(casebase_path(str(folder), "blue", robot)))
        retained = {cid for cid, rec in base.records.items() if rec.origin == "retained"}
        seen[robot].append((base.step, retained))


@pytest.mark.slow
def test_sigkilled_decision_processes_lose_no_retained_case(tmp_path) -> None:
    folder = tmp_path / "learned"
    folder.mkdir()
    for robot in (1, 2):  # empty bases: every play reactive, every goal retained
        save_learned(learned(CaseBase(cases=())), str(casebase_path(str(folder), "blue", robot)))
    rng = np.random.default_rng(7)
    sets = [f'run.folder="{tmp_path / "runs"}"', f"trials={TRIALS}", 'sim.scenario="midfield"', "sim.seed=7",
            'blue.strategy="qcbr"', f'blue.learning={{folder="{folder}", policy={{min_uses=1000000}}, share={{bytes_per_s=500.0}}}}',
            # a kill every few seconds makes every run short: the backoff would grow to its cap
            "run.restart.max_restarts=100", "run.restart.backoff_cap_s=0.4"]
    seen: dict[int, list] = {1: [], 2: []}
    kills = []
    with launch(COMPOSE, sets, probe=False, stop_signal=signal.SIGTERM) as running:
        deadline = time.monotonic() + 240.0  # within the test's timeout: a stalled launch fails below
        next_kill = time.monotonic() + 10.0
        while not running.ended and time.monotonic() < deadline:
            read_bases(folder, seen)
            # the kills begin once a case is retained, so that some process dies holding one,
            # however fast the machine plays (the first goal may take a trial or two)
            holding = any(seen[robot][-1][1] for robot in (1, 2))
            if len(kills) < KILLS and time.monotonic() >= next_kill and (holding or kills):
                robot = 1 + len(kills) % 2
                pid = decision_pid(running.proc.pid, robot)
                if pid is not None:
                    os.kill(pid, signal.SIGKILL)
                    kills.append((robot, pid, len(seen[robot][-1][1])))  # retained cases it had
                    next_kill = time.monotonic() + float(rng.uniform(1.0, 3.0))
            time.sleep(0.05)
        stalled = not running.ended
        finished = running.finish(30.0)
    read_bases(folder, seen)
    print("kills (robot, pid, retained cases then):", kills,
          "final (step, retained):", [(seen[r][-1][0], len(seen[r][-1][1])) for r in (1, 2)])
    assert not stalled, f"the launch did not end within its deadline: {len(finished.results)} trials played"
    assert len(kills) == KILLS and all(not alive(pid) for _, pid, _ in kills)
    assert any(retained for _, _, retained in kills)  # some process was killed holding retained cases
    assert finished.returncode == 0, finished.stderr[-2000:]
    assert len(finished.results) == TRIALS
    # A restarted process steps again at once: each kill costs a few ticks stepped without its
    # robot's command (each after the bridge's 1 s deadline), not the rest of a trial.
    misses = [trial["deadline_misses"] for trial in finished.results]
    assert sum(misses) <= 10 * KILLS, f"deadline misses per trial {misses}: a restarted process did not step again"
    for robot in (1, 2):
        steps = [step for step, _ in seen[robot]]
        assert steps == sorted(steps), f"robot {robot}: a restarted process forgot its file"
        for (_, before), (_, after) in zip(seen[robot], seen[robot][1:]):
            assert before <= after, f"robot {robot}: retained cases lost: {sorted(before - after)}"
    learned_steps = [seen[r][-1][0] for r in (1, 2)]
    assert sum(learned_steps) > 0 and any(seen[r][-1][1] for r in (1, 2))  # they did learn
    # and told each other, across processes: a file holds a case its teammate retained
    assert any(cid.startswith(f"retained-blue-{3 - r}-") for r in (1, 2) for cid in seen[r][-1][1])
