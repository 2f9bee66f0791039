"""`tests/processes/world_build_probe.py` (docs/performance.md, "One physics client a launch"):
it builds a scene's trials on new clients and on one kept client, and prints both costs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).with_name("world_build_probe.py")


def test_the_probe_times_a_trial_s_start_on_a_new_and_on_a_kept_client() -> None:
    done = subprocess.run([sys.executable, str(SCRIPT), "--rounds", "2", "--scenario", "wing"], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    figures = json.loads(done.stdout.splitlines()[-1])
    assert (figures["rounds"], figures["scenario"]) == (2, "wing")
    assert figures["new_client_cpu_ms"] > 0 and figures["kept_client_cpu_ms"] > 0


def test_bad_counts_are_refused_before_anything_starts() -> None:
    done = subprocess.run([sys.executable, str(SCRIPT), "--rounds", "0"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "--rounds" in done.stderr and done.stdout == ""


def test_an_unknown_scene_is_refused_before_anything_starts() -> None:
    done = subprocess.run([sys.executable, str(SCRIPT), "--scenario", "nowhere"], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 2 and "--scenario: nowhere" in done.stderr and done.stdout == ""
