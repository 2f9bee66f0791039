"""Revise: credit counts per outcome, the Wilson utility and the "keeps failing" test."""

import math

import msgspec
import pytest
from hypothesis import given, settings, strategies as st

from qcbr.credit import OUTCOMES, CaseRecord, Credit, credited, failing, utility, wilson
from qcbr.errors import QcbrError

counts = st.integers(0, 60)
credits = st.builds(Credit, goal=counts, shot=counts, lost=counts, out=counts, blocked=counts,
                    timeout=counts)
FAILURES = ("lost", "out", "blocked", "timeout")


@settings(max_examples=200, deadline=None)
@given(st.lists(st.sampled_from(OUTCOMES), max_size=80))
def test_counts_add_up(outcomes):
    c = Credit()
    for outcome in outcomes:
        c = credited(c, outcome)
    assert c.uses == len(outcomes)
    assert {name: getattr(c, name) for name in OUTCOMES} == {name: outcomes.count(name) for name in OUTCOMES}


@settings(max_examples=300, deadline=None)
@given(credits)
def test_utility_is_in_the_unit_interval_and_below_the_observed_rate(c):
    u = utility(c)
    assert 0.0 <= u <= 1.0
    if c.uses:
        assert u <= (c.goal + 0.5 * c.shot) / c.uses + 1e-12
        low, high = wilson(c.goal + 0.5 * c.shot, c.uses)
        assert low <= high


@settings(max_examples=300, deadline=None)
@given(credits, st.sampled_from(("shot",) + FAILURES))
def test_utility_is_monotone_in_goals(c, other):
    more = credited(c, "goal")
    assert utility(more) > utility(c)
    if getattr(c, other):  # a play that ended otherwise, turned into a goal
        turned = msgspec.structs.replace(more, **{other: getattr(c, other) - 1})
        assert utility(turned) > utility(c)


def test_an_unused_case_is_worth_nothing_and_a_shot_half_a_goal():
    assert utility(Credit()) == 0.0
    assert utility(Credit(shot=2)) == pytest.approx(utility(Credit(goal=1, lost=1)))
    assert utility(Credit(lost=5, out=3)) == 0.0


def test_wilson_lower_bound_by_hand():
    # 3 goals in 4 plays: p = 0.75, z = 1.96
    z2, p, n = 1.96 ** 2, 0.75, 4
    want = (p + z2 / (2 * n) - 1.96 * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))) / (1 + z2 / n)
    assert utility(Credit(goal=3, timeout=1)) == pytest.approx(want)
    assert want == pytest.approx(0.3006, abs=1e-4)


def test_failing_needs_uses_and_a_low_upper_bound():
    # no success in n plays: upper bound z^2 / (n + z^2) < 0.15 from n = 22 on
    assert not failing(Credit(lost=21), min_uses=3, below=0.15)
    assert failing(Credit(lost=22), min_uses=3, below=0.15)
    assert not failing(Credit(lost=22), min_uses=23, below=0.15)
    assert not failing(Credit(), min_uses=0, below=0.15)
    assert failing(Credit(lost=2), min_uses=2, below=0.7)
    assert not failing(Credit(goal=1, lost=40), min_uses=3, below=0.01)


@settings(max_examples=200, deadline=None)
@given(credits, st.integers(0, 50), st.floats(0.0, 1.0))
def test_a_failing_case_has_a_lower_utility_than_the_level(c, min_uses, below):
    if failing(c, min_uses, below):
        assert c.uses >= min_uses and utility(c) < below


def test_unknown_outcome_is_refused():
    with pytest.raises(QcbrError, match="unknown outcome 'own_goal'"):
        credited(Credit(), "own_goal")


def test_record_round_trips_and_omits_defaults():
    rec = CaseRecord(origin="retained", created=4, credit=Credit(goal=2, lost=1))
    data = msgspec.json.encode(rec)
    assert data == b'{"origin":"retained","created":4,"credit":{"goal":2,"lost":1}}'
    assert msgspec.json.decode(data, type=CaseRecord) == rec
    assert msgspec.json.encode(CaseRecord()) == b"{}"
    with pytest.raises(msgspec.ValidationError, match=">= 0"):
        msgspec.json.decode(b'{"credit":{"goal":-1}}', type=CaseRecord)
    with pytest.raises(msgspec.ValidationError, match="origin"):
        msgspec.json.decode(b'{"origin":"stolen"}', type=CaseRecord)


@settings(max_examples=300, deadline=None)
@given(credits, st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_a_shot_counts_for_its_weight(c, low, high):
    low, high = sorted((low, high))
    assert c.successes_at(0.0) == c.goal and c.successes == c.successes_at(0.5)
    assert utility(c, low) <= utility(c, high) + 1e-12  # a shot never lowers a case's worth
    assert failing(c, 1, 0.3, high) <= failing(c, 1, 0.3, low)
    if c.shot == 0:
        assert utility(c, low) == utility(c, high)


def test_with_goals_only_a_saved_shot_is_worth_a_miss():
    assert utility(Credit(goal=1, shot=4), 0.0) == utility(Credit(goal=1, lost=4), 0.0)
    assert failing(Credit(shot=30), 3, 0.15, 0.0) and not failing(Credit(shot=30), 3, 0.15)
