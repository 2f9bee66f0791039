"""Coordinator election alone."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings, strategies as st

from processes.election import Claim, Election


def test_the_closest_robot_to_the_ball_coordinates() -> None:
    assert Election().step([Claim(1, 2.0), Claim(2, 0.8), Claim(3, 1.5)]) == 2


def test_ties_go_to_the_lower_robot_number() -> None:
    assert Election().step([Claim(3, 1.0), Claim(2, 1.0), Claim(4, 1.0)]) == 2


def test_fallen_and_blind_robots_do_not_coordinate() -> None:
    assert Election().step([Claim(1, 0.5, fallen=True), Claim(2, math.inf), Claim(3, 2.5)]) == 3


def test_stable_against_noisy_distances_that_a_naive_rule_flips_on() -> None:
    rng = np.random.default_rng(4)
    stable, naive = Election(hysteresis_m=0.3), Election(hysteresis_m=0.0)
    changes = {id(stable): 0, id(naive): 0}
    last = {}
    for tick in range(400):
        claims = [Claim(1, 1.00 + rng.normal(0, 0.08)), Claim(2, 1.05 + rng.normal(0, 0.08))]
        for e in (stable, naive):
            c = e.step(claims)
            changes[id(e)] += int(id(e) in last and last[id(e)] != c)
            last[id(e)] = c
    assert changes[id(stable)] <= 1
    assert changes[id(naive)] > 50


def test_a_clearly_closer_robot_takes_over() -> None:
    e = Election(hysteresis_m=0.3)
    assert e.step([Claim(1, 1.0), Claim(2, 1.2)]) == 1
    assert e.step([Claim(1, 1.0), Claim(2, 0.8)]) == 1  # within the hysteresis
    assert e.step([Claim(1, 1.0), Claim(2, 0.6)]) == 2


def test_a_vanished_coordinator_is_replaced_and_nobody_seeing_the_ball_keeps_the_sitting_one() -> None:
    e = Election()
    assert e.step([Claim(1, 1.0), Claim(2, 2.0)]) == 1
    assert e.step([Claim(1), Claim(2)]) == 1  # ball lost by all: robot 1 still leads the search
    assert e.step([Claim(2)]) == 2  # robot 1 is no longer heard from
    assert e.step([Claim(2, 3.0), Claim(3, 2.9)]) == 2  # back in play, within the hysteresis


@settings(max_examples=60)
@given(st.lists(st.lists(st.tuples(st.integers(1, 4), st.one_of(st.just(math.inf), st.floats(0, 6)), st.booleans()),
                         min_size=1, max_size=4), max_size=30))
def test_robots_given_the_same_claims_agree(rounds) -> None:
    a, b = Election(), Election()
    for claims in rounds:
        claims = [Claim(r, d, f) for r, d, f in {r: (r, d, f) for r, d, f in claims}.values()]
        assert a.step(claims) == b.step(list(reversed(claims)))
