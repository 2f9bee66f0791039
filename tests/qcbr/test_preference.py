"""Worth in the ranking (qcbr.preference): the worthiest of the first applicable cases is played,
for both retrievers; with equal worth, or none given, retrieval is Algorithm 1 / Ros et al. exactly."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from qcbr.cases import Case, CaseBase, Kick, MetricPart, MetricScene, Problem, Solution, Wait, WalkTo
from qcbr.errors import QcbrError
from qcbr.generate import generate_casebase, random_scenes
from qcbr.learned import LearningPolicy, credit, learned, preference
from qcbr.metric import MetricRetriever
from qcbr.preference import Preference, posterior_worth
from qcbr.retrieval import Retriever

KICK = Solution(coordinator=(WalkTo(target="ball"), Kick()), teammates=((Wait(),),))

worths = st.lists(st.sampled_from([0.0, 0.1, 0.25, 0.5, 1.0]), min_size=1, max_size=12)


@given(worths, st.integers(1, 15), st.sampled_from([0.0, 0.25, 1.0]))
def test_pick_is_the_first_worthiest_within_the_depth(ws, depth, default):
    ids = [f"c{i}" for i in range(len(ws))]
    known = {i: w for i, w in zip(ids, ws) if w != 0.1}  # 0.1 stands for "no record"
    k = Preference(worth=known, default=default, depth=depth).pick(ids)
    seen = [known.get(i, default) for i in ids[:depth]]
    assert 0 <= k < min(depth, len(ids))
    assert seen[k] == max(seen) and seen.index(max(seen)) == k


def test_depth_must_be_positive():
    with pytest.raises(QcbrError, match="depth"):
        Preference(worth={}, default=0.25, depth=0)


def test_posterior_worth_starts_at_the_prior_and_follows_the_plays():
    assert posterior_worth(0, 0, 0.25, 2.0) == 0.25
    assert posterior_worth(0, 2, 0.25, 2.0) == pytest.approx(0.125)
    assert posterior_worth(3, 4, 0.25, 2.0) == pytest.approx(3.5 / 6)


generated = st.tuples(st.integers(1, 300), st.integers(0, 2**32 - 1), st.integers(0, 2), st.integers(0, 2))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(generated, st.integers(1, 20))
def test_equal_worth_is_todays_retrieval(spec, depth):
    n, seed, mates, opps = spec
    rng = np.random.default_rng(seed)
    cb = generate_casebase(n, rng, mates, opps)
    q, m = Retriever(cb), MetricRetriever(cb)
    q0, m0 = Retriever(cb), MetricRetriever(cb)
    q.prefer = m.prefer = Preference(worth={}, default=0.25, depth=depth)
    for problem, scene in random_scenes(8, rng, mates, opps) + [(c.problem, c.metric) for c in cb.cases[:4]]:
        assert q.retrieve(problem) == q0.retrieve(problem)
        assert m.retrieve(scene) == m0.retrieve(scene)


def qcase(case_id, mate):
    return Case(id=case_id, problem=Problem(teammates=(mate,), ball="f,c", opponents=("rf,f",)), solution=KICK)


PROBLEM = Problem(teammates=("l,f",), ball="f,c", opponents=("rf,f",))


def test_a_proven_near_case_beats_an_untried_exact_match():
    cb = CaseBase(cases=(qcase("exact", "l,f"), qcase("near", "lf,f")))
    r = Retriever(cb)
    assert r.retrieve(PROBLEM).case_id == "exact"  # Algorithm 1: the exact match, at once
    lb = learned(cb)
    for outcome in ("goal", "goal", "lost"):
        lb = credit(lb, "near", outcome)
    r.prefer = preference(lb, LearningPolicy(rank_by_worth=True))
    found = r.retrieve(PROBLEM)
    assert found.case_id == "near" and found.ranking[0].id == "near" and found.ranking[1].id == "exact"
    assert found.sim < 1.0 and found.assignment.teammates == (0,)


def test_an_exact_match_that_keeps_failing_gives_way_to_an_untried_candidate():
    cb = CaseBase(cases=(qcase("exact", "l,f"), qcase("near", "lf,f")))
    lb = credit(learned(cb), "exact", "lost")
    policy = LearningPolicy(rank_by_worth=True)
    r = Retriever(cb)
    r.prefer = preference(lb, policy)
    assert r.retrieve(PROBLEM).case_id == "near"  # 0.5/3 against an untried 0.25
    r.prefer = preference(credit(credit(lb, "near", "lost"), "near", "blocked"), policy)
    assert r.retrieve(PROBLEM).case_id == "exact"  # now the exact match has failed less


def mcase(case_id, mate):
    metric = MetricPart(ball=(0.0, 0.0), coordinator=(-0.2, 0.0, 0.0), teammates=(mate,),
                        opponents=((1.0, -1.0),), ball_scope=(0.5, 0.5), opponent_scopes=((0.6, 0.6),))
    return Case(id=case_id, problem=Problem(teammates=("l,f",), ball="f,c", opponents=("rf,f",)),
                solution=KICK, metric=metric)


def test_the_metric_method_weighs_its_ranking_the_same_way():
    cb = CaseBase(cases=(mcase("cheap", (0.0, 1.0)), mcase("dear", (0.0, 1.6))))
    scene = MetricScene(coordinator=(-0.2, 0.0, 0.0), ball=(0.0, 0.0), teammates=((0.0, 1.0),),
                        opponents=((1.0, -1.0),))
    r = MetricRetriever(cb)
    assert r.retrieve(scene).case.id == "cheap"
    lb = credit(credit(learned(cb), "dear", "goal"), "cheap", "lost")
    r.prefer = preference(lb, LearningPolicy(rank_by_worth=True))
    found = r.retrieve(scene)
    assert found.case.id == "dear" and [x.id for x in found.ranking] == ["dear", "cheap"]
    assert found.teammates == (0,)


def test_no_preference_without_rank_by_worth():
    lb = credit(learned(CaseBase(cases=(qcase("a", "l,f"),))), "a", "goal")
    assert preference(lb, LearningPolicy()) is None
    p = preference(lb, LearningPolicy(rank_by_worth=True, prior=0.5, prior_weight=1.0, rank_depth=3))
    assert p.worth == {"a": pytest.approx(0.75)} and p.default == 0.5 and p.depth == 3


@pytest.mark.parametrize("field, value", [("rank_depth", 0), ("prior", 1.5), ("prior_weight", 0.0)])
def test_bad_policy_values_are_refused(field, value):
    with pytest.raises(QcbrError, match=field):
        LearningPolicy(**{field: value})


def test_lower_worth_keeps_the_ranking_s_first_until_a_case_has_scored():
    cb = CaseBase(cases=(qcase("exact", "l,f"), qcase("near", "lf,f")))
    policy = LearningPolicy(rank_by_worth=True, worth="lower")
    r = Retriever(cb)
    r.prefer = preference(credit(learned(cb), "exact", "lost"), policy)
    assert r.retrieve(PROBLEM).case_id == "exact"  # a loss and an untried case are both worth 0
    r.prefer = preference(credit(credit(learned(cb), "exact", "lost"), "near", "goal"), policy)
    assert r.retrieve(PROBLEM).case_id == "near"
    assert r.prefer.default == 0.0 and r.prefer.worth["near"] > 0.0


def test_a_margin_keeps_a_case_worth_much_elsewhere_out_of_a_scene_it_matches_loosely():
    far = Case(id="far", problem=Problem(teammates=("l,f",), ball="rf,c", opponents=("r,f",)), solution=KICK)
    cb = CaseBase(cases=(qcase("exact", "l,f"), far))
    lb = credit(credit(learned(cb), "far", "goal"), "far", "goal")
    r = Retriever(cb, threshold=0.5)
    assert [x.id for x in r.retrieve(PROBLEM).ranking] == ["exact", "far"]
    r.prefer = preference(lb, LearningPolicy(rank_by_worth=True, worth="lower"))
    assert r.retrieve(PROBLEM).case_id == "far"
    r.prefer = preference(lb, LearningPolicy(rank_by_worth=True, worth="lower", rank_margin=1))
    assert r.retrieve(PROBLEM).case_id == "exact" and r.prefer.margin == 1


@given(worths, st.lists(st.integers(0, 6), min_size=12, max_size=12), st.integers(0, 3))
def test_a_margin_picks_the_worthiest_within_it_or_the_first(ws, dists, margin):
    ids = [f"c{i}" for i in range(len(ws))]
    p = Preference(worth=dict(zip(ids, ws)), default=0.0, depth=8, margin=margin)
    k = p.pick(ids, dists[:len(ids)])
    n = min(8, len(ids))
    near = min(dists[:n]) + margin
    allowed = [0] + [i for i in range(1, n) if dists[i] <= near]
    assert k in allowed and ws[k] == max(ws[i] for i in allowed)


def test_with_goals_only_a_case_that_scores_beats_one_whose_shots_are_saved():
    # the wing's lesson (docs/learning-in-play.md): many saved shots must not outrank fewer goals
    cb = CaseBase(cases=(qcase("shooter", "l,f"), qcase("passer", "lf,f")))
    lb = learned(cb)
    for outcome in ("shot",) * 8:
        lb = credit(lb, "shooter", outcome)
    for outcome in ("goal", "goal", "lost", "lost", "lost"):
        lb = credit(lb, "passer", outcome)
    r = Retriever(cb)
    r.prefer = preference(lb, LearningPolicy(rank_by_worth=True))
    assert r.retrieve(PROBLEM).case_id == "shooter"  # (4 + 0.5) / 10 against (2 + 0.5) / 7
    r.prefer = preference(lb, LearningPolicy(rank_by_worth=True, shot_weight=0.0))
    assert r.retrieve(PROBLEM).case_id == "passer"  # 0.5 / 10 against 2.5 / 7
