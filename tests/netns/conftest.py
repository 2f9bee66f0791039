"""Fixtures of the namespace tests: team networks torn down on every exit path, or a skip that
says why namespaces cannot be made here."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import pytest

from netns_harness import NetnsUnavailable, TeamNetwork


@pytest.fixture
def team_network() -> Iterator[Callable[[int], TeamNetwork]]:
    """Makes TeamNetworks of N robot hosts (plus the simulator host); all closed at the end."""
    made: list[TeamNetwork] = []

    def make(robots: int) -> TeamNetwork:
        try:
            made.append(TeamNetwork(robots))
        except NetnsUnavailable as exc:
            pytest.skip(f"network namespaces cannot be created here: {exc}")
        return made[-1]

    yield make
    for network in made:
        network.close()
