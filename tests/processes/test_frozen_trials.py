"""Seeded trials replay as frozen: trial 0 of every strategy on every packaged scene, played by
the roles' own declarations on the in-process bus (:mod:`role_chain`, the single-process
launch's wiring without zenoh), ends as it did when the file was written (commit ca04711, the
last before the role contract and the local bus): same outcome, same time, same retrieved cases.
They are played with the filter's fixed particle count (``adaptive = false``), the default when
they were frozen: the oracle that the speed work's exact changes changed nothing. The adaptive
count of today's default plays otherwise; ``tests/e2e/test_frozen_launch_trials.py`` freezes it.

A change that alters play on purpose (a strategy, a step's cost) regenerates the file, and says
so in its commit: ``cross experiment --trials 1 --single-process`` writes the same fields.
"""

from __future__ import annotations

import pytest
from frozen_play import FROZEN, play_frozen


@pytest.mark.slow
@pytest.mark.parametrize("frozen", FROZEN, ids=lambda r: f"{r['scenario']}-{r['strategy']}")
def test_a_seeded_trial_replays_as_frozen(frozen) -> None:
    assert play_frozen(frozen) == (frozen["outcome"], frozen["t_outcome_s"], frozen["cases"])
