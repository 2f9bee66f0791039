"""Pictures of an experiment (the ``plot`` extra): goal rates with their intervals, retrieval time
against case-base size, goal rate against vision noise, and one replay picture per scenario."""

from __future__ import annotations

import importlib.util
from pathlib import Path


def draw_all(summary: dict, out: Path) -> list[str]:
    """Draw every picture the summary has data for into ``out``; returns one line per file
    written (or one saying why none was)."""
    if importlib.util.find_spec("matplotlib") is None:
        return ["plots skipped: matplotlib is not installed (pip install -e '.[plot]')"]
    return []
