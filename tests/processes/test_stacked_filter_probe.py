"""`tests/processes/stacked_filter_probe.py` (docs/performance.md, "Where the rest goes"): the
stacked form of localization's motion update and estimate gives every robot the pose the role
gives it, to the bit, and the probe prints both timings."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).with_name("stacked_filter_probe.py")


def test_the_stacked_filter_gives_each_robot_the_roles_pose_and_both_are_timed() -> None:
    done = subprocess.run([sys.executable, str(SCRIPT), "--steps", "20", "--repeat", "1"], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    figures = json.loads(done.stdout.splitlines()[-1])
    assert figures["same_poses"] is True
    assert figures["per_robot_us_per_tick"] > 0 and figures["stacked_us_per_tick"] > 0


def test_bad_counts_are_refused_before_anything_starts() -> None:
    done = subprocess.run([sys.executable, str(SCRIPT), "--steps", "0"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "--steps" in done.stderr and done.stdout == ""
