"""The metric baseline of Ros et al.: each applicability test, the ranking, and vectorised = loop."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from qcbr.cases import Case, CaseBase, Kick, MetricPart, MetricScene, Problem, Solution, Wait
from qcbr.errors import QcbrError
from qcbr.generate import generate_casebase, random_scenes
from qcbr.metric import MetricRetriever
from qcbr.metric_reference import metric_retrieve_reference

PROBLEM = Problem(teammates=("l,f",), ball="f,vc", opponents=("rf,f",))


def mcase(case_id, ball=(0.0, 0.0), coordinator=(-0.2, 0.0, 0.0), mate=(0.0, 1.0),
          opp=(1.0, -1.0), scope=(0.5, 0.3), opp_scope=(0.4, 0.4), target=(4.5, 0.0)):
    return Case(id=case_id, problem=PROBLEM,
                solution=Solution(coordinator=(Kick(),), teammates=((Wait(),),)),
                metric=MetricPart(ball=ball, coordinator=coordinator, teammates=(mate,),
                                  opponents=(opp,), ball_scope=scope, opponent_scopes=(opp_scope,),
                                  ball_target=target))


def scene(ball=(0.0, 0.0), coordinator=(-0.2, 0.0, 0.0), mate=(0.0, 1.0), opp=(1.0, -1.0)):
    return MetricScene(ball=ball, coordinator=coordinator, teammates=(mate,), opponents=(opp,))


def retrieve(cases, s, **kw):
    cb = CaseBase(cases=tuple(cases))
    got = MetricRetriever(cb, **kw).retrieve(s)
    want = metric_retrieve_reference(cb, s, **kw)
    assert (got.case.id, got.fallback, got.teammates) == (want.case.id, want.fallback, want.teammates)
    assert [r.id for r in got.ranking] == [r.id for r in want.ranking]
    return got


def test_identical_scene_is_retrieved_with_similarity_one():
    r = retrieve([mcase("c")], scene())
    assert (r.case.id, r.fallback, r.teammates) == ("c", False, (0,))
    assert r.sim == pytest.approx(1.0) and r.cost_m == pytest.approx(0.0, abs=1e-6)


def test_ball_must_be_strictly_inside_the_ellipse():
    inside = retrieve([mcase("c")], scene(ball=(0.49, 0.0), coordinator=(0.29, 0.0, 0.0),
                                          mate=(0.49, 1.0), opp=(1.49, -1.0)))
    assert inside.case.id == "c" and inside.sim == pytest.approx(math.exp(-(0.49 / 0.5) ** 2), rel=1e-5)
    assert retrieve([mcase("c")], scene(ball=(0.0, 0.31))).fallback  # tau_y = 0.3


def test_opponents_must_be_covered_after_adaptation():
    # the ball moved by +0.3 in x; the case's opponent moves with it to (1.3, -1.0)
    moved = dict(ball=(0.3, 0.0), coordinator=(0.1, 0.0, 0.0), mate=(0.3, 1.0))
    assert not retrieve([mcase("c")], scene(opp=(1.3, -1.0), **moved)).fallback
    assert retrieve([mcase("c")], scene(opp=(1.3, -0.55), **moved)).fallback


def test_cost_threshold_over_coordinator_and_teammates():
    # teammate 1.2 m and coordinator 0.4 m from their adapted places: 1.6 m > 1.5 m
    far = scene(coordinator=(-0.6, 0.0, 0.0), mate=(1.2, 1.0))
    assert retrieve([mcase("c")], far).fallback
    r = retrieve([mcase("c")], far, cost_threshold_m=1.7)
    assert r.cost_m == pytest.approx(1.6, abs=1e-5)


def test_ball_path_must_be_free():
    blocked = scene(opp=(2.0, 0.1))  # on the way from the ball to the goal
    covering = mcase("c", opp=(2.0, 0.1))
    assert retrieve([covering], blocked).fallback
    assert not retrieve([covering], blocked, clearance_m=0.05).fallback
    assert not retrieve([mcase("c", opp=(2.0, 0.1), target=None)], blocked).fallback


def test_ranking_by_cost_then_similarity_then_order():
    s = scene()
    cheap_far_ball = mcase("cheap", ball=(0.2, 0.0), coordinator=(-0.0, 0.0, 0.0), mate=(0.2, 1.0),
                           opp=(1.2, -1.0))  # adapted positions coincide: cost 0, sim < 1
    costly_exact = mcase("costly", mate=(0.0, 1.5))  # sim 1, cost 0.5
    twin = mcase("twin", ball=(0.2, 0.0), coordinator=(-0.0, 0.0, 0.0), mate=(0.2, 1.0),
                 opp=(1.2, -1.0))
    r = retrieve([costly_exact, cheap_far_ball, twin], s)
    assert [x.id for x in r.ranking] == ["cheap", "twin", "costly"]


def test_teammates_get_the_cheapest_assignment():
    two = Problem(teammates=("l,f", "r,f"), ball="f,vc", opponents=())
    c = Case(id="c", problem=two, solution=Solution(coordinator=(Kick(),), teammates=((Wait(),),) * 2),
             metric=MetricPart(ball=(0, 0), coordinator=(-0.2, 0, 0), teammates=((0, 1), (0, -1)),
                               opponents=(), opponent_scopes=()))
    s = MetricScene(ball=(0, 0), coordinator=(-0.2, 0, 0), teammates=((0, -1), (0, 1)), opponents=())
    r = retrieve([c], s)
    assert r.teammates == (1, 0) and r.cost_m == pytest.approx(0.0, abs=1e-6)


def test_other_shapes_and_missing_metric_parts():
    assert retrieve([mcase("c")], MetricScene(ball=(0, 0), coordinator=(0, 0, 0), teammates=(),
                                              opponents=())).fallback
    bare = Case(id="bare", problem=PROBLEM,
                solution=Solution(coordinator=(Kick(),), teammates=((Wait(),),)))
    with pytest.raises(QcbrError, match=r"case 'bare' \(cases\[1\]\) has no metric part"):
        MetricRetriever(CaseBase(cases=(mcase("c"), bare)))


@pytest.mark.parametrize("kwargs", [{"cost_threshold_m": -1.0}, {"clearance_m": float("nan")},
                                    {"top": -2}])
def test_bad_parameters(kwargs):
    with pytest.raises(QcbrError):
        MetricRetriever(CaseBase(cases=(mcase("c"),)), **kwargs)


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([(1, 2), (0, 1), (2, 1), (3, 3)]))
def test_vectorised_equals_reference_on_generated_bases(seed, shape):
    cb = generate_casebase(300, np.random.default_rng(seed), *shape)
    queries = [s for _, s in random_scenes(10, np.random.default_rng([seed, 1]), *shape)]
    queries += [c.metric for c in cb.cases[:5]]  # scenes that surely have a candidate
    for s in queries:
        retrieve(cb.cases, s, cost_threshold_m=3.0)
