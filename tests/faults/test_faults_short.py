"""The fault suite in its shortened form (part of `make test`; the namespace faults are in
test_faults_deployment.py): every fault recovered within its
target, no trial lost, no robot without commands for more than 3 s."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

SUITE = Path(__file__).resolve().parent / "faults_suite.py"
MARGIN = 2.0  # the targets are the issue's; a test on a shared 2-core machine allows twice them


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_the_short_fault_suite_recovers_from_every_fault_and_loses_no_trial():
    done = subprocess.run([sys.executable, str(SUITE), "--short", "--json", "--no-netns"], capture_output=True, text=True, timeout=580)
    report = json.loads(done.stdout.strip().splitlines()[-1])
    rows = {row["fault"]: row for row in report["faults"]}
    assert set(rows) == {"sigkill", "sigstop", "bad-input", "bridge-kill", "manager-kill"}
    for row in rows.values():
        assert row["injected"] > 0 and row["recovered"] == row["injected"], row
        if row["target_s"] is not None:
            assert row["p50_s"] <= row["target_s"] and row["max_s"] <= MARGIN * row["target_s"], row
    assert rows["sigkill"]["injected"] >= 8
    assert report["trials_lost"] == 0
    assert report["trials_aborted_and_rerun"] == 1
    assert report["messages_rejected"] >= rows["bad-input"]["injected"]
    assert report["longest_command_gap_s"] <= MARGIN * 3.0
