"""``python -m sim_bridge bench --json`` runs both measurements and prints the contract's JSON."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest


@pytest.mark.slow
def test_bench_prints_both_realtime_factors():
    process = subprocess.run([sys.executable, "-m", "sim_bridge", "bench", "--json"], capture_output=True, text=True,
                             timeout=280)
    assert process.returncode == 0, process.stderr
    figures = json.loads(process.stdout)
    assert sorted(figures) == ["lockstep_realtime_factor", "physics_realtime_factor"]
    assert all(isinstance(value, float) and value > 0 for value in figures.values())
