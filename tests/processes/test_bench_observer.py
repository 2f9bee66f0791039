"""`tests/processes/bench_observer.py` (docs/performance.md, "The bench's probe"): the bench's
trial with and without the probe's per-tick streams, the same play either way."""

from __future__ import annotations

from pathlib import Path

from script_run import figures, refusal

SCRIPT = Path(__file__).with_name("bench_observer.py")


def test_the_trial_plays_alike_heard_in_full_or_by_its_clock_alone() -> None:
    probe = figures(SCRIPT, "--rounds", "1", timeout=300)
    assert probe["with_streams"]["outcome"] == probe["clock_only"]["outcome"] == ["goal"]
    assert all(v > 0 for way in ("with_streams", "clock_only") for v in probe[way]["cpu_s_per_sim_s"])
    assert len(probe["cpu_with_over_without"]) == 1 and probe["median_ratio"] > 0


def test_bad_counts_are_refused_before_anything_starts() -> None:
    assert "--rounds" in refusal(SCRIPT, "--rounds", "0")
