"""Fixtures of the namespace tests: team networks torn down on every exit path, or a skip that
says why namespaces cannot be made here."""

from netns_harness import team_network  # noqa: F401 (a fixture)
