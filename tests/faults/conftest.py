"""Fixtures of the fault tests: the team networks of tests/netns."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "netns"))

from netns_harness import team_network  # noqa: E402,F401 (a fixture)
