"""`tests/processes/chain_bench.py --polls` (docs/performance.md, "Fewer polls") counts what the node
shell does in a real play of the bench's trial: the roles' own steps in a real PyBullet world."""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path

from script_run import figures, refusal

SCRIPT = Path(__file__).with_name("chain_bench.py")


def test_the_shell_looks_at_a_node_about_once_a_step_and_counting_changes_no_play() -> None:
    counted, plain = (figures(SCRIPT, "--repeat", "1", "--steady", *flags, timeout=300) for flags in (["--polls"], []))
    assert "polls_per_tick" not in plain
    assert (counted["ticks"], counted["outcome"]) == (plain["ticks"], plain["outcome"])
    # four robots' six roles each step once a tick; a shell that polled every node on every input
    # it received looked at them 68 times a tick for those 24 steps
    assert counted["steps_per_tick"] >= 20
    assert counted["polls_per_tick"] <= 1.5 * counted["steps_per_tick"]
    # the interpreter that played, since its build moves every figure (docs/performance.md)
    assert plain["python"] == f"{platform.python_version()} {os.path.realpath(sys.executable)}"


def test_a_repeat_below_one_is_refused() -> None:
    assert "--repeat" in refusal(SCRIPT, "--repeat", "0")
