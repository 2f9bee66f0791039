"""Fixtures of the security tests: a fresh credentials folder (outside the repository)."""

from __future__ import annotations

from pathlib import Path

import pytest

from cross import security
from security_harness import TEAMS


@pytest.fixture
def creds(tmp_path) -> Path:
    """A credentials folder for the teams blue and red (plus sim and observer)."""
    folder = tmp_path / "creds"
    security.make_credentials(folder, TEAMS)
    return folder
