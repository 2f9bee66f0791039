"""`tests/processes/stacked_filter_probe.py` (docs/performance.md, "Where the rest goes"): the
stacked form of localization's motion update and estimate gives every robot the pose the role
gives it, to the bit, and the probe prints both timings."""

from __future__ import annotations

from pathlib import Path

from script_run import figures, refusal

SCRIPT = Path(__file__).with_name("stacked_filter_probe.py")


def test_the_stacked_filter_gives_each_robot_the_roles_pose_and_both_are_timed() -> None:
    probe = figures(SCRIPT, "--steps", "20", "--repeat", "1")
    assert probe["same_poses"] is True
    assert probe["per_robot_us_per_tick"] > 0 and probe["stacked_us_per_tick"] > 0


def test_bad_counts_are_refused_before_anything_starts() -> None:
    assert "--steps" in refusal(SCRIPT, "--steps", "0")
