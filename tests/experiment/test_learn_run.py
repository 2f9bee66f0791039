"""A real small ``cross experiment --learn`` on the full stack: the runner SIGKILLed after its first
snapshot, rerun, and every training trial in the stream's ledger exactly once; the snapshots whole
and learning only forward; the start and the last snapshot evaluated frozen on the held-out seed."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from experiment.learn import learning_cell
from experiment.results import load_records
from qcbr.casebase_io import load_learned

MATCH = Path(__file__).parents[2] / "compose" / "match.toml"
ARGS = ["--learn", "3", "--learn-every", "1", "--trials", "1", "--scenarios", "midfield", "--strategies", "qcbr",
        "--single-process", "--jobs", "1", "--no-plots"]


def experiment(out: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "experiment", "--compose", str(MATCH), "--out", str(out), *ARGS],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_a_killed_learning_run_resumes_without_counting_a_training_trial_twice(tmp_path):
    out = tmp_path / "out"
    stream = out / "learn" / "qcbr"
    first = experiment(out)
    deadline = time.monotonic() + 400
    while time.monotonic() < deadline and first.poll() is None and not (stream / "snapshots" / "000001").exists():
        time.sleep(0.2)
    assert first.poll() is None, first.stderr.read()
    first.send_signal(signal.SIGKILL)
    first.wait(timeout=30)
    time.sleep(3)  # its launch notices its parent is gone and stops (CROSS_MANAGER_PID)

    second = experiment(out)
    _, err = second.communicate(timeout=800)
    assert second.returncode == 0, err

    ledger = [json.loads(line) for line in (stream / "training.jsonl").read_text().splitlines()]
    assert [c["chunk"] for c in ledger] == [0, 1, 2]
    assert [c["first_trial"] for c in ledger] == [0, 1, 2] and [c["done"] for c in ledger] == [1, 2, 3]
    snapshots = sorted(p.name for p in (stream / "snapshots").iterdir())
    assert snapshots == ["000001", "000002", "000003"]  # no half-written .partial left
    steps = [[load_learned(str(p / f"blue-{r}.json")).step for r in (1, 2) if (p / f"blue-{r}.json").exists()]
             for p in sorted((stream / "snapshots").iterdir())]
    assert all(a <= b for earlier, later in zip(steps, steps[1:]) for a, b in zip(earlier, later))
    assert sum(steps[-1]) > 0  # the robots did learn: some play was credited

    evaluated = {r.strategy: r for r in load_records(out)}
    assert set(evaluated) == {"qcbr", learning_cell("qcbr", stream / "snapshots" / "000003", True)}
    assert all(r.seed == 1 and r.trial == 0 for r in evaluated.values())  # the held-out seed
    report = json.loads((out / "report.json").read_text())
    assert [(p["strategy"], p["training_trials"], p["trials"]) for p in report["learning"]["curve"]] == [
        ("qcbr", 0, 1), ("qcbr", 3, 1)]
    # the resumed run played chunks 1 and 2 (chunk 0 was snapshotted before the kill), and says so
    training = report["learning"]["training_throughput"]
    assert training["trials"] == 2 and training["sim_s"] > 0 and training["trials_per_hour"] > 0
