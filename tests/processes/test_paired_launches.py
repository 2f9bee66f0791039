"""`tests/processes/paired_launches.py` (docs/performance.md): the script plays real
multi-process launches of two trees at once and prints their figures; bad trees and counts are
refused before anything starts."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).parent
REPO = HERE.parents[1]
SCRIPT = HERE / "paired_launches.py"


def test_one_round_plays_both_trees_at_once_and_prints_their_ratio() -> None:
    done = subprocess.run([sys.executable, str(SCRIPT), "--rounds", "1", f"a={REPO}", f"b={REPO}"],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    first_round, summary = (json.loads(line) for line in done.stdout.splitlines()[-2:])
    for name in ("a", "b"):
        figures = first_round[name]
        assert figures["cpu_s_per_sim_s"] > 0 and figures["realtime_factor"] > 0 and figures["p95_ms"] > 0
        assert summary[name]["cpu_s_per_sim_s"] == [figures["cpu_s_per_sim_s"]]
    ratio = first_round["b"]["cpu_s_per_sim_s"] / first_round["a"]["cpu_s_per_sim_s"]
    assert summary["cpu_b_over_a"] == [round(ratio, 3)]


def test_alone_the_trees_play_in_turns_and_the_speed_ratio_is_printed() -> None:
    done = subprocess.run([sys.executable, str(SCRIPT), "--rounds", "2", "--alone", "--single-process",
                           f"a={REPO}", f"b={REPO}"], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    *rounds, summary = (json.loads(line) for line in done.stdout.splitlines()[-3:])
    assert [list(r) for r in rounds] == [["round", "a", "b"], ["round", "b", "a"]]  # the order of play
    for index, played in enumerate(rounds):
        speed = played["b"]["realtime_factor"] / played["a"]["realtime_factor"]
        assert summary["realtime_b_over_a"][index] == round(speed, 3)


def test_a_tree_s_overrides_reach_its_launches_only() -> None:
    # an override its compose file refuses fails the one tree's launch, after the other's played
    # (the same two trees without it play: the tests above)
    done = subprocess.run([sys.executable, str(SCRIPT), "--rounds", "1", "--alone", "--set", "b:run.process_per=team",
                           f"a={REPO}", f"b={REPO}"], capture_output=True, text=True, timeout=600)
    assert done.returncode != 0 and "b's bench trial failed" in done.stderr, done.stderr
    assert "a's bench trial failed" not in done.stderr


@pytest.mark.parametrize("argv, named", [
    (["a=/nonexistent", f"b={REPO}"], "a=/nonexistent"),
    ([f"{REPO}", f"b={REPO}"], str(REPO)),
    (["--rounds", "0", f"a={REPO}", f"b={REPO}"], "--rounds"),
    (["--set", "c:trials=2", f"a={REPO}", f"b={REPO}"], "'c' is not one of the trees"),
    (["--set", "a-trials", f"a={REPO}", f"b={REPO}"], "NAME:KEY=VALUE"),
])
def test_bad_trees_and_counts_are_refused_before_anything_starts(argv: list[str], named: str) -> None:
    done = subprocess.run([sys.executable, str(SCRIPT), *argv], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and named in done.stderr and done.stdout == ""
