"""`tests/processes/message_cost.py` (docs/performance.md) runs end to end: real zenoh sessions
over loopback, a real echo subprocess for each way of taking a sample, one JSON line."""

from __future__ import annotations

from pathlib import Path

from script_run import figures, refusal

SCRIPT = Path(__file__).with_name("message_cost.py")


def test_each_way_of_taking_a_message_is_measured_from_a_real_echo() -> None:
    cost = figures(SCRIPT, "--messages", "50", "--rounds", "1")
    assert set(cost["us_per_message"]) == {"thread", "direct", "channel"}
    for way in cost["us_per_message"].values():
        # every answered ping cost the echo some CPU and took some time to come back
        assert way["total"] > 0 and way["rtt_us"] > 0 and len(way["rounds_total"]) == 1


def test_bad_counts_are_refused_before_anything_starts() -> None:
    assert "--messages" in refusal(SCRIPT, "--messages", "0")
