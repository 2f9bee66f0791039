"""Worth in context (qcbr.preference "In context", LearningPolicy.context): a play is credited in
the scene context it was decided in, and a retrieval that names its context weighs the cases'
worth there; without a context, or with no credit in context, retrieval is what it was."""

import msgspec
import pytest
from hypothesis import given, strategies as st

from qcbr.cases import Case, CaseBase, MetricPart, MetricScene
from qcbr.casebase_io import load_learned, save_learned
from qcbr.credit import MAX_CONTEXTS, CaseRecord, Credit, InContext, credited_in
from qcbr.errors import QcbrError
from qcbr.learned import LearnedCaseBase, LearningPolicy, learned, preference
from qcbr.metric import MetricRetriever
from qcbr.preference import Preference
from qcbr.retrieval import Retriever

from worth_scene import CB, KICK, MID, PROBLEM, WING, played

SCENE = LearningPolicy(rank_by_worth=True, context="scene")
FLAT = LearningPolicy(rank_by_worth=True, context="scene", context_prior="flat")


def test_a_play_in_context_counts_in_all_and_in_its_context():
    lb = played(learned(CB), "near", ["goal", "lost"], MID)
    lb = played(lb, "near", ["lost"], WING)
    rec = lb.record("near")
    assert rec.credit == Credit(goal=1, lost=2) and lb.step == 3
    assert rec.contexts == (InContext(MID, Credit(goal=1, lost=1)), InContext(WING, Credit(lost=1)))
    assert played(learned(CB), "near", ["goal"], None).record("near").contexts == ()


def test_the_least_played_context_makes_room():
    rec = CaseRecord()
    for i in range(MAX_CONTEXTS):
        rec = credited_in(rec, "goal", f"c{i}")
    rec = credited_in(rec, "goal", "c0")  # c0 has two plays now; c1 is the first of the least played
    rec = credited_in(rec, "lost", "new")
    names = [c.context for c in rec.contexts]
    assert len(names) == MAX_CONTEXTS and "c1" not in names and names[-1] == "new" and "c0" in names
    assert rec.credit.uses == MAX_CONTEXTS + 2


def test_a_case_proven_in_one_context_gives_way_in_another_where_it_fails():
    lb = played(learned(CB), "near", ["goal", "goal", "goal"], MID)
    r = Retriever(CB)
    r.prefer = preference(lb, SCENE)
    assert r.retrieve(PROBLEM, MID).case_id == "near"
    assert r.retrieve(PROBLEM, WING).case_id == "near"  # "case" prior: its overall worth, until tried
    r.prefer = preference(played(lb, "near", ["lost"] * 4, WING), SCENE)
    assert r.retrieve(PROBLEM, MID).case_id == "near"
    assert r.retrieve(PROBLEM, WING).case_id == "exact"
    assert r.retrieve(PROBLEM).case_id == "near"  # no context: the overall worth (3 of 7 against untried)


def test_flat_prior_carries_nothing_from_other_contexts():
    lb = played(learned(CB), "near", ["goal", "goal", "goal"], MID)
    r = Retriever(CB)
    r.prefer = preference(lb, FLAT)
    assert r.prefer.local and r.retrieve(PROBLEM, MID).case_id == "near"
    assert r.retrieve(PROBLEM, WING).case_id == "exact"  # untried here: Algorithm 1's first


def test_the_metric_method_reads_its_worth_in_context_the_same_way():
    def mcase(case_id, mate):
        metric = MetricPart(ball=(0.0, 0.0), coordinator=(-0.2, 0.0, 0.0), teammates=(mate,),
                            opponents=((1.0, -1.0),), ball_scope=(0.5, 0.5), opponent_scopes=((0.6, 0.6),))
        return Case(id=case_id, problem=PROBLEM, solution=KICK, metric=metric)

    cb = CaseBase(cases=(mcase("cheap", (0.0, 1.0)), mcase("dear", (0.0, 1.6))))
    scene = MetricScene(coordinator=(-0.2, 0.0, 0.0), ball=(0.0, 0.0), teammates=((0.0, 1.0),),
                        opponents=((1.0, -1.0),))
    r = MetricRetriever(cb)
    r.prefer = preference(played(learned(cb), "dear", ["goal", "goal"], MID), FLAT)
    assert r.retrieve(scene, MID).case.id == "dear" and r.retrieve(scene, WING).case.id == "cheap"


worths = st.dictionaries(st.sampled_from(["a", "b", "c", "d"]), st.sampled_from([0.0, 0.25, 0.5, 1.0]))


@given(worths, st.sampled_from([None, MID]))
def test_without_worth_in_context_a_context_changes_nothing(worth, context):
    ids = ["a", "b", "c", "d"]
    plain = Preference(worth=worth, default=0.25, depth=4)
    assert plain.pick(ids, None, context) == plain.pick(ids)
    other = Preference(worth=worth, default=0.25, depth=4, in_context={WING: {"a": 1.0}})
    assert other.pick(ids, None, context) == plain.pick(ids)


def test_the_memo_keeps_the_contexts_apart():
    lb = played(played(learned(CB), "near", ["goal"] * 3, MID), "near", ["lost"] * 4, WING)
    r = Retriever(CB, memo=8)
    r.prefer = preference(lb, SCENE)
    assert [r.retrieve(PROBLEM, c).case_id for c in (MID, WING, MID, WING)] == ["near", "exact"] * 2


def test_credit_in_context_is_written_as_version_3_and_read_back(tmp_path):
    path = str(tmp_path / "cb.json")
    plain = played(learned(CB), "near", ["goal"], None)
    save_learned(plain, path)
    assert '"qcbr-casebase/2"' in open(path).read()
    lb = played(plain, "near", ["lost"], WING)
    save_learned(lb, path)
    assert '"qcbr-casebase/3"' in open(path).read() and load_learned(path) == lb


def test_a_version_2_file_with_contexts_and_a_context_given_twice_are_refused(tmp_path):
    path = tmp_path / "cb.json"
    save_learned(played(learned(CB), "near", ["lost"], WING), str(path))
    raw = msgspec.json.decode(path.read_bytes())
    path.write_bytes(msgspec.json.encode({**raw, "format": "qcbr-casebase/2"}))
    with pytest.raises(QcbrError, match=r"records\['near'\].contexts: .*qcbr-casebase/3"):
        load_learned(str(path))
    twice = CaseRecord(credit=Credit(lost=2), contexts=(InContext(WING, Credit(lost=1)),) * 2)
    with pytest.raises(QcbrError, match="given twice"):
        LearnedCaseBase(cases=CB, records={"near": twice}, step=2)


def test_bad_context_policies_are_refused():
    for field, value in (("context", "field"), ("context_prior", "wide")):
        with pytest.raises(msgspec.ValidationError, match=field):
            msgspec.convert({field: value}, LearningPolicy)
