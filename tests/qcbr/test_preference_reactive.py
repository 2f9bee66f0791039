"""The reactive play competes (qcbr.preference "The reactive play competes",
LearningPolicy.reactive_competes): the reactive fallback keeps a record of its own plays, and
retrieval plays it wherever it is worth more than each applicable case weighed; without it,
retrieval is what it was."""

import msgspec
import pytest
from hypothesis import given, strategies as st

from qcbr.cases import Case, CaseBase, MetricPart, MetricScene
from qcbr.casebase_io import load_learned, save_learned
from qcbr.credit import CaseRecord, Credit, InContext
from qcbr.errors import QcbrError
from qcbr.learned import LearnedCaseBase, LearningPolicy, credit, keeping_reactive, learned, maintain, preference
from qcbr.learned_stats import learning_summary
from qcbr.metric import MetricRetriever
from qcbr.preference import Preference
from qcbr.retrieval import REACTIVE_ID, Retriever

from worth_scene import CB, KICK, MID, PROBLEM, WING, played

COMPETES = LearningPolicy(rank_by_worth=True, reactive_competes=True)
IN_CONTEXT = LearningPolicy(rank_by_worth=True, reactive_competes=True, context="scene")


def test_the_reactive_play_is_credited_only_in_a_base_that_keeps_its_record():
    kept = played(keeping_reactive(learned(CB)), REACTIVE_ID, ["goal", "lost"], MID)
    assert kept.reactive.credit == Credit(goal=1, lost=1) and kept.step == 2
    assert kept.reactive.contexts == (InContext(MID, Credit(goal=1, lost=1)),)
    plain = learned(CB)
    assert played(plain, REACTIVE_ID, ["goal"]) is plain  # not kept: not counted, as before
    with pytest.raises(QcbrError, match="unknown outcome"):
        credit(kept, REACTIVE_ID, "won")


def test_a_case_worse_than_the_reactive_play_gives_way_to_it():
    r = Retriever(CB)
    base = played(keeping_reactive(learned(CB)), REACTIVE_ID, ["goal", "goal", "lost"])
    r.prefer = preference(base, COMPETES)  # reactive worth (2 + 0.5) / 5 = 0.5, the untried cases 0.25
    found = r.retrieve(PROBLEM)
    assert found.fallback and found.case_id == REACTIVE_ID
    assert [c.id for c in found.ranking] == ["exact", "near"]  # the cases it outweighed, for the record
    r.prefer = preference(played(base, "near", ["goal"] * 3), COMPETES)  # near: 3.5 / 5 = 0.7
    assert r.retrieve(PROBLEM).case_id == "near"
    r.prefer = preference(base, LearningPolicy(rank_by_worth=True))  # the positive control: off
    assert r.retrieve(PROBLEM).case_id == "exact"


def test_ties_go_to_the_cases_so_an_untried_reactive_play_changes_nothing():
    r = Retriever(CB)
    r.prefer = preference(keeping_reactive(learned(CB)), COMPETES)
    assert r.prefer.reactive == r.prefer.default and r.retrieve(PROBLEM).case_id == "exact"


def test_in_context_the_reactive_play_wins_only_where_it_earned_it():
    base = played(keeping_reactive(learned(CB)), REACTIVE_ID, ["goal"] * 3, MID)
    base = played(base, REACTIVE_ID, ["lost"] * 6, WING)
    base = played(base, "exact", ["goal", "lost"], WING)  # exact: (1 + 0.5) / 4 = 0.375 in all and in the wing
    r = Retriever(CB)
    r.prefer = preference(base, IN_CONTEXT)
    assert r.retrieve(PROBLEM, MID).fallback  # 0.3 overall, (3 + 2 * 0.3) / 5 = 0.72 in midfield
    assert r.retrieve(PROBLEM, WING).case_id == "exact"  # (0 + 2 * 0.3) / 8 = 0.075 in the wing
    assert r.retrieve(PROBLEM).case_id == "exact"  # no context: 0.3 overall against 0.375
    flat = preference(base, LearningPolicy(rank_by_worth=True, reactive_competes=True, context="scene",
                                           context_prior="flat"))
    assert flat.local and flat.pick(["near"], None, "elsewhere") == 0  # untried there: the prior, a tie


def test_the_metric_method_lets_the_reactive_play_compete_the_same_way():
    metric = MetricPart(ball=(0.0, 0.0), coordinator=(-0.2, 0.0, 0.0), teammates=((0.0, 1.0),),
                        opponents=((1.0, -1.0),), ball_scope=(0.5, 0.5), opponent_scopes=((0.6, 0.6),))
    cb = CaseBase(cases=(Case(id="only", problem=PROBLEM, solution=KICK, metric=metric),))
    scene = MetricScene(coordinator=(-0.2, 0.0, 0.0), ball=(0.0, 0.0), teammates=((0.0, 1.0),),
                        opponents=((1.0, -1.0),))
    r = MetricRetriever(cb)
    base = keeping_reactive(learned(cb))
    r.prefer = preference(base, COMPETES)
    assert r.retrieve(scene).case.id == "only"  # the positive control: the case applies
    r.prefer = preference(played(base, "only", ["lost"] * 4), COMPETES)
    found = r.retrieve(scene)
    assert found.fallback and found.case.id == REACTIVE_ID and [c.id for c in found.ranking] == ["only"]


worths = st.dictionaries(st.sampled_from(["a", "b", "c", "d"]), st.sampled_from([0.0, 0.25, 0.5, 1.0]))


@given(worths, st.sampled_from([None, MID]), st.sampled_from([0.0, 0.25, 1.0]))
def test_the_reactive_play_replaces_a_pick_only_when_worth_more(worth, context, reactive):
    ids = ["a", "b", "c", "d"]
    plain = Preference(worth=worth, default=0.25, depth=4)
    competing = Preference(worth=worth, default=0.25, depth=4, reactive=reactive)
    k = plain.pick(ids, None, context)
    best = worth.get(ids[k], 0.25)
    assert competing.pick(ids, None, context) == (None if reactive > best else k)


def test_the_reactive_record_is_written_as_version_4_and_read_back(tmp_path):
    path = str(tmp_path / "cb.json")
    save_learned(played(learned(CB), "near", ["goal"]), path)
    assert '"qcbr-casebase/2"' in open(path).read() and '"reactive"' not in open(path).read()
    base = played(keeping_reactive(learned(CB)), REACTIVE_ID, ["lost"], WING)
    save_learned(base, path)
    assert '"qcbr-casebase/4"' in open(path).read() and load_learned(path) == base
    assert maintain(played(base, "near", ["lost"] * 9), COMPETES).reactive == base.reactive  # never forgotten


def test_a_reactive_record_in_an_older_version_or_with_an_origin_is_refused(tmp_path):
    path = tmp_path / "cb.json"
    save_learned(played(keeping_reactive(learned(CB)), REACTIVE_ID, ["lost"]), str(path))
    raw = msgspec.json.decode(path.read_bytes())
    path.write_bytes(msgspec.json.encode({**raw, "format": "qcbr-casebase/3"}))
    with pytest.raises(QcbrError, match=r"cb.json: reactive: .*qcbr-casebase/4.*qcbr-casebase/3"):
        load_learned(str(path))
    with pytest.raises(QcbrError, match="reactive: the reactive play's record"):
        LearnedCaseBase(cases=CB, records={}, reactive=CaseRecord(origin="retained"))


def test_competing_without_ranking_by_worth_is_refused():
    with pytest.raises(QcbrError, match="reactive_competes needs rank_by_worth"):
        LearningPolicy(reactive_competes=True)
    with pytest.raises(msgspec.ValidationError, match="reactive_competes needs rank_by_worth"):
        msgspec.convert({"reactive_competes": True}, LearningPolicy)


def test_stats_show_the_reactive_play_apart_from_the_cases():
    base = played(keeping_reactive(learned(CB)), REACTIVE_ID, ["goal", "lost"])
    s = learning_summary(base)
    assert s["reactive"]["uses"] == 2 and s["reactive"]["goal"] == 1 and s["credited"] == 0 and s["plays"] == 0
    assert learning_summary(learned(CB))["reactive"] is None
