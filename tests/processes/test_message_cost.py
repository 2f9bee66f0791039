"""`tests/processes/message_cost.py` (docs/performance.md) runs end to end: real zenoh sessions
over loopback, a real echo subprocess for each way of taking a sample, one JSON line."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).with_name("message_cost.py")


def test_each_way_of_taking_a_message_is_measured_from_a_real_echo() -> None:
    done = subprocess.run([sys.executable, str(SCRIPT), "--messages", "50", "--rounds", "1"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    figures = json.loads(done.stdout.splitlines()[-1])
    assert set(figures["us_per_message"]) == {"thread", "direct", "channel"}
    for way in figures["us_per_message"].values():
        # every answered ping cost the echo some CPU and took some time to come back
        assert way["total"] > 0 and way["rtt_us"] > 0 and len(way["rounds_total"]) == 1


def test_bad_counts_are_refused_before_anything_starts() -> None:
    done = subprocess.run([sys.executable, str(SCRIPT), "--messages", "0"], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 2 and "--messages" in done.stderr and done.stdout == ""
