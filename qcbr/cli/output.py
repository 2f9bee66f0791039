"""How subcommands print: JSON on stdout with ``--json``, otherwise a short human form."""

from __future__ import annotations

import json
import sys
from typing import Any


def emit(obj: Any, as_json: bool, human: str | None = None) -> None:
    """Print ``obj`` as one JSON document, or ``human`` (falling back to indented JSON)."""
    if as_json or human is None:
        json.dump(obj, sys.stdout, indent=None if as_json else 2)
        sys.stdout.write("\n")
    else:
        sys.stdout.write(human.rstrip("\n") + "\n")
