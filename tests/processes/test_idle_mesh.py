"""`tests/processes/idle_mesh.py` (docs/performance.md) runs end to end: a real router hub and
real peer sessions in processes of their own, over loopback, measured while idle; one JSON line."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from script_run import figures, refusal

SCRIPT = Path(__file__).with_name("idle_mesh.py")


def test_each_lease_is_measured_on_a_real_mesh() -> None:
    idle = figures(SCRIPT, "--peers", "2", "--hold-s", "0.5", "--rounds", "1", "--lease-s", "1.5", "--lease-s", "10")
    assert set(idle["lease_s"]) == {"1.5", "10.0"}
    for mesh in idle["lease_s"].values():
        # the hub and two peers, each linked to each other: at least three connections on the machine
        # CPU-s per wall second: no more than the machine has (a count of clock ticks would be more)
        assert len(mesh["cpu_s_per_wall_s"]) == 1 and 0 <= mesh["cpu_s_per_wall_s"][0] < (os.cpu_count() or 1)
        assert mesh["tcp_connections"][0] >= 3


@pytest.mark.parametrize("flag", ["--peers", "--hold-s", "--rounds", "--lease-s"])
def test_bad_counts_are_refused_before_anything_starts(flag: str) -> None:
    assert flag in refusal(SCRIPT, flag, "0")
