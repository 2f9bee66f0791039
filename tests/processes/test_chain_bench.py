"""`tests/processes/chain_bench.py --polls` (docs/performance.md, "Fewer polls") counts what the node
shell does in a real play of the bench's trial: the roles' own steps in a real PyBullet world."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).with_name("chain_bench.py")


def _bench(*flags: str) -> dict:
    done = subprocess.run([sys.executable, str(SCRIPT), "--repeat", "1", "--steady", *flags],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.splitlines()[-1])


def test_the_shell_looks_at_a_node_about_once_a_step_and_counting_changes_no_play() -> None:
    counted, plain = _bench("--polls"), _bench()
    assert "polls_per_tick" not in plain
    assert (counted["ticks"], counted["outcome"]) == (plain["ticks"], plain["outcome"])
    # four robots' six roles each step once a tick; a shell that polled every node on every input
    # it received looked at them 68 times a tick for those 24 steps
    assert counted["steps_per_tick"] >= 20
    assert counted["polls_per_tick"] <= 1.5 * counted["steps_per_tick"]


def test_a_repeat_below_one_is_refused() -> None:
    done = subprocess.run([sys.executable, str(SCRIPT), "--repeat", "0"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "--repeat" in done.stderr and done.stdout == ""
