"""Algorithm 1: the paper's worked example, its rules, and the vectorised retriever against the loop."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from qcbr import retrieval
from qcbr.cases import OBJECT_LABELS, Case, CaseBase, Kick, Problem, SearchBall, Solution, Wait
from qcbr.cli.demo import FIG6_CASES, FIG6_PROBLEM
from qcbr.errors import QcbrError
from qcbr.generate import generate_casebase, random_scenes
from qcbr.packing import pack
from qcbr.retrieval import Retriever
from qcbr.retrieval_reference import retrieve_reference
from qcbr.similarity import score


def case(case_id, mates, ball, opps, goal=None):
    return Case(id=case_id, problem=Problem(teammates=tuple(mates), ball=ball, opponents=tuple(opps), goal=goal),
                solution=Solution(coordinator=(Kick(),), teammates=tuple((Wait(),) for _ in mates)))


def base(*cases):
    return CaseBase(cases=tuple(cases))


# --- the worked example of the paper (Fig. 6) -------------------------------------------------

@pytest.mark.parametrize("matching", ["best", "fixed"])
def test_fig6_numbers(matching):
    got = {c.id: score(FIG6_PROBLEM, c.problem, matching) for c in FIG6_CASES.cases}
    assert (got["case1"].dist, got["case1"].sim, got["case1"].cost) == (6, 0.8125, 1)
    assert (got["case2"].dist, got["case2"].sim, got["case2"].cost) == (0, 1.0, 0)
    assert (got["case3"].dist, got["case3"].sim, got["case3"].cost) == (2, 0.9375, 0)


def test_fig6_retrieves_case2_then_case3():
    r = Retriever(FIG6_CASES).retrieve(FIG6_PROBLEM)
    assert (r.case.id, r.sim, r.dist, r.cost, r.fallback) == ("case2", 1.0, 0, 0, False)
    assert [c.id for c in r.ranking] == ["case2", "case3", "case1"]
    without2 = base(FIG6_CASES.cases[0], FIG6_CASES.cases[2])
    r = Retriever(without2).retrieve(FIG6_PROBLEM)
    assert (r.case.id, r.sim, r.dist, r.cost) == ("case3", 0.9375, 2, 0)


# --- the rules of Algorithm 1 ---------------------------------------------------------------

def test_cost_ranks_before_similarity():
    # a: SimQ 0.9375 but CostQ 1; b: SimQ 0.875, CostQ 0 -> b wins
    p = Problem(teammates=("l,f",), ball="f,vc", opponents=("l,c",))
    a = case("a", ["l,m"], "f,vc", ["l,c"])
    b = case("b", ["l,f"], "f,m", ["l,c"])
    r = Retriever(base(a, b), threshold=0.5).retrieve(p)
    assert r.case.id == "b" and [x.id for x in r.ranking] == ["b", "a"]


def test_ties_go_to_case_base_order_and_exact_matches_return_the_first():
    p = Problem(teammates=(), ball="f,c", opponents=("l,c",))
    cb = base(case("x", [], "f,m", ["l,c"]), case("e1", [], "f,c", ["l,c"]),
              case("y", [], "f,vc", ["l,c"]), case("e2", [], "f,c", ["l,c"]))
    r = Retriever(cb, threshold=0.5).retrieve(p)
    assert r.case.id == "e1" and [x.id for x in r.ranking] == ["e1", "e2", "x", "y"]


def test_threshold_is_strict_and_an_exact_match_needs_none():
    p = Problem(teammates=(), ball="f,c", opponents=())
    near = case("near", [], "f,m", [])  # DistQ 1 of 8: SimQ 0.875
    assert Retriever(base(near), threshold=0.875).retrieve(p).fallback
    assert Retriever(base(near), threshold=0.874).retrieve(p).case.id == "near"
    exact = case("exact", [], "f,c", [])
    assert Retriever(base(near, exact), threshold=1.0).retrieve(p).case.id == "exact"


def test_no_candidate_gives_the_reactive_case():
    p = Problem(teammates=("l,f",), ball="f,vc", opponents=())
    r = Retriever(base(case("far", ["r,ft"], "b,ft", []))).retrieve(p)
    assert r.fallback and r.case.id == "reactive" and r.sim is None and r.ranking == ()
    assert r.case.solution.coordinator[0] == SearchBall()
    assert len(r.case.solution.teammates) == 1
    assert r.to_builtins()["case"] == "reactive"


def test_only_cases_of_the_problem_shape_match():
    p = Problem(teammates=("l,f",), ball="f,vc", opponents=("l,c",))
    other_shape = case("two-opps", ["l,f"], "f,vc", ["l,c", "r,c"])
    assert Retriever(base(other_shape)).retrieve(p).fallback
    mixed = base(other_shape, case("one-opp", ["l,f"], "f,c", ["l,c"]))
    assert Retriever(mixed).retrieve(p).case.id == "one-opp"


def test_best_matching_swaps_interchangeable_objects():
    p = Problem(teammates=("l,f", "r,f"), ball="f,vc", opponents=("lf,c", "rf,m"))
    swapped = case("s", ["r,f", "l,f"], "f,vc", ["rf,m", "lf,c"])
    best = Retriever(base(swapped)).retrieve(p)
    assert (best.sim, best.cost) == (1.0, 0)
    assert best.assignment.teammates == (1, 0) and best.assignment.opponents == (1, 0)
    fixed = Retriever(base(swapped), threshold=0.0, matching="fixed").retrieve(p)
    assert (fixed.dist, fixed.cost) == (4 + 4 + 3 + 3, 8) and fixed.assignment.teammates == (0, 1)


@pytest.mark.parametrize("kwargs, message", [
    ({"threshold": 1.5}, "threshold must be a number in"),
    ({"threshold": float("nan")}, "threshold must be a number in"),
    ({"matching": "greedy"}, "unknown matching 'greedy'"),
    ({"top": -1}, "top must be a non-negative integer"),
])
def test_bad_parameters(kwargs, message):
    with pytest.raises(QcbrError, match=message):
        Retriever(FIG6_CASES, **kwargs)


def test_top_zero_still_retrieves():
    r = Retriever(FIG6_CASES, top=0).retrieve(FIG6_PROBLEM)
    assert r.case.id == "case2" and r.ranking == ()


def test_retrieval_memory_per_case_in_the_four_object_setting():
    cb = generate_casebase(3000, np.random.default_rng(0))
    for blocks in (pack(cb), pack(cb, fuse3_min_rows=0)):
        assert sum(b.nbytes for b in blocks.values()) / len(cb) <= 16


# --- the vectorised retriever equals the reference loop ----------------------------------------

SHAPES = [(1, 2), (0, 1), (2, 2), (3, 1), (1, 4)]
FEW_LABELS = ["f,vc", "f,c", "lf,c", "l,f", "l,vf", "rf,f", "b,ft"]  # many ties and exact matches


GOALS = ["none", "all", "mixed"]  # no goal anywhere, a goal in every case and problem, or some


@st.composite
def retrieval_inputs(draw):
    labels = st.sampled_from(draw(st.sampled_from([FEW_LABELS, list(OBJECT_LABELS)])))
    v, k = draw(st.sampled_from(SHAPES))
    goals = draw(st.sampled_from(GOALS))

    def goal():
        if goals == "none" or (goals == "mixed" and draw(st.booleans())):
            return None
        return draw(labels)

    def problem(shape):
        return Problem(teammates=tuple(draw(labels) for _ in range(shape[0])), ball=draw(labels),
                       opponents=tuple(draw(labels) for _ in range(shape[1])), goal=goal())

    n = draw(st.integers(0, 40))
    shapes = [(v, k) if draw(st.booleans()) or draw(st.booleans()) else draw(st.sampled_from(SHAPES))
              for _ in range(n)]
    cases = [case(f"c{i}", *(lambda p: (p.teammates, p.ball, p.opponents, p.goal))(problem(s)))
             for i, s in enumerate(shapes)]
    p = problem((v, k))
    if cases and draw(st.booleans()):  # often the problem is a case's, reordered
        same = [c for c in cases if c.problem.shape == (v, k)]
        if same:
            q = draw(st.sampled_from(same)).problem
            p = Problem(teammates=tuple(draw(st.permutations(q.teammates))), ball=q.ball,
                        opponents=tuple(draw(st.permutations(q.opponents))), goal=q.goal)
    return base(*cases), p


LAYOUTS = ["default", "vectorised", "fuse3", "batches"]  # default: small blocks are scanned


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(retrieval_inputs(), st.sampled_from(["best", "fixed"]),
       st.sampled_from([0.0, 0.5, 0.75, 0.9, 1.0]), st.integers(0, 6), st.sampled_from(LAYOUTS))
def test_vectorised_equals_reference(inputs, matching, threshold, top, layout):
    cb, p = inputs
    r = Retriever(cb, threshold=threshold, matching=matching, top=top)
    saved = retrieval.BATCH_MIN_ROWS, retrieval.ONE_PASS_MAX_ROWS, retrieval.SCAN_MAX_ROWS
    try:
        if layout != "default":  # the numpy path, which large case bases take
            retrieval.SCAN_MAX_ROWS = -1
        if layout == "fuse3":
            r.blocks = pack(cb, fuse3_min_rows=0)
        if layout == "batches":  # every CostQ level its own batch, no one-pass shortcut
            retrieval.BATCH_MIN_ROWS, retrieval.ONE_PASS_MAX_ROWS = 1, 0
        got = r.retrieve(p)
    finally:
        retrieval.BATCH_MIN_ROWS, retrieval.ONE_PASS_MAX_ROWS, retrieval.SCAN_MAX_ROWS = saved
    assert got == retrieve_reference(cb, p, threshold, matching, top)


@settings(max_examples=200, deadline=None)
@given(retrieval_inputs(), st.sampled_from(["best", "fixed"]))
def test_simq_is_in_unit_interval_and_best_never_worse(inputs, matching):
    cb, p = inputs
    for c in cb.cases:
        if c.problem.layout == p.layout:
            s = score(p, c.problem, matching)
            assert 0.0 <= s.sim <= 1.0 and s.cost <= s.dist
            assert score(p, c.problem, "best").dist <= score(p, c.problem, "fixed").dist


def test_generated_bases_agree_with_the_reference():
    cb = generate_casebase(600, np.random.default_rng(7))
    r = Retriever(cb)
    for problem, _ in random_scenes(25, np.random.default_rng(8)):
        assert r.retrieve(problem) == retrieve_reference(cb, problem)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(1, 300), st.integers(0, 2**32 - 1), st.integers(0, 2), st.integers(0, 2), st.integers(1, 6))
def test_a_memo_answers_exactly_as_scoring_afresh(n, seed, mates, opps, memo):
    rng = np.random.default_rng(seed)
    cb = generate_casebase(n, rng, mates, opps)
    problems = [p for p, _ in random_scenes(6, rng, mates, opps)] + [c.problem for c in cb.cases[:3]]
    remembering, afresh = Retriever(cb, memo=memo), Retriever(cb)
    for problem in problems + problems[::-1] + problems:  # repeats, some already evicted
        assert remembering.retrieve(problem) == afresh.retrieve(problem)
    assert len(remembering._memo) <= memo


def test_a_memo_repeats_the_very_retrieval_and_forgets_it_when_worth_changes():
    from qcbr.preference import Preference
    cb = base(case("exact", ["l,f"], "f,c", ["rf,f"]), case("near", ["lf,f"], "f,c", ["rf,f"]))
    r = Retriever(cb, memo=4)
    problem = Problem(teammates=("l,f",), ball="f,c", opponents=("rf,f",))
    first = r.retrieve(problem)
    assert r.retrieve(problem) is first and first.case_id == "exact"
    r.prefer = Preference(worth={"exact": 0.0}, default=0.25, depth=4)
    assert r.retrieve(problem).case_id == "near"


@pytest.mark.parametrize("memo", [-1, 1.5, True])
def test_a_bad_memo_is_refused(memo):
    with pytest.raises(QcbrError, match="memo"):
        Retriever(base(case("a", ["l,f"], "f,c", ["rf,f"])), memo=memo)
