"""Case-base files (qcbr-casebase/1): loading, validation errors, atomic saving, mirroring, generation."""

import json
import os

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from qcbr import eopra
from qcbr.casebase_io import load_casebase, load_problem, save_casebase
from qcbr.cases import OBJECT_LABELS, Case, Kick, Pass, Problem, Solution, Turn, Wait, WalkTo
from qcbr.errors import QcbrError
from qcbr.generate import generate_casebase, random_scenes
from qcbr.mirror import SUFFIX, augment, mirror_case, mirror_label

ISSUE_EXAMPLE = {
    "format": "qcbr-casebase/1",
    "cases": [{
        "id": "c1",
        "problem": {"teammates": ["l,f"], "ball": "f,vc", "opponents": ["l,c", "rf,f"]},
        "solution": {"coordinator": [{"action": "kick", "target": "goal"}],
                     "teammates": [[{"action": "wait"}]]},
    }],
}


def write(tmp_path, doc, name="cb.json"):
    path = tmp_path / name
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return str(path)


def with_case(**changes):
    doc = json.loads(json.dumps(ISSUE_EXAMPLE))
    second = json.loads(json.dumps(doc["cases"][0]))
    second["id"] = "c2"
    for dotted, value in changes.items():
        node = second
        *path, last = dotted.split(".")
        for key in path:
            node = node[int(key)] if key.isdigit() else node[key]
        node[last] = value
    doc["cases"].append(second)
    return doc


def test_the_issue_example_loads(tmp_path):
    cb = load_casebase(write(tmp_path, ISSUE_EXAMPLE))
    case = cb.cases[0]
    assert case.id == "c1" and case.problem.ball == "f,vc"
    assert case.solution.coordinator == (Kick(target="goal"),)
    assert case.solution.teammates == ((Wait(),),)
    assert case.problem.shape == (1, 2)


def test_save_then_load_is_the_identity(tmp_path):
    cb = generate_casebase(30, np.random.default_rng(1))
    path = str(tmp_path / "out.json")
    save_casebase(cb, path)
    assert load_casebase(path) == cb
    assert json.loads(open(path).read())["format"] == "qcbr-casebase/1"
    assert [p for p in os.listdir(tmp_path) if p != "out.json"] == []  # no temporary left


def test_saving_replaces_the_file_atomically(tmp_path):
    path = str(tmp_path / "cb.json")
    save_casebase(generate_casebase(5, np.random.default_rng(1)), path)
    inode_before = os.stat(path).st_ino
    save_casebase(generate_casebase(7, np.random.default_rng(2)), path)
    assert len(load_casebase(path)) == 7
    assert os.stat(path).st_ino != inode_before  # a new file renamed over the old one


@pytest.mark.parametrize("change, expected", [
    ({"problem.ball": "x,y"}, r"case 'c2' \(cases\[1\]\) problem.ball: unknown label 'x,y'"),
    ({"problem.ball": "eq"}, r"problem.ball: unknown label 'eq'"),
    ({"problem.teammates": ["l,q"]}, r"case 'c2' \(cases\[1\]\) problem.teammates\[0\]: unknown label"),
    ({"problem.opponents": "l,c"}, r"problem.opponents: Expected `array`, got `str`"),
    ({"problem.ball": 3}, r"problem.ball: Expected `str`, got `int`"),
    ({"problem.extra": 1}, r"case 'c2' \(cases\[1\]\) problem: Object contains unknown field `extra`"),
    ({"solution.coordinator": [{"action": "jump"}]},
     r"solution.coordinator\[0\].action: unknown action 'jump' \(expected one of walk_to\|kick"),
    ({"solution.coordinator": [{"action": "kick", "force": 1}]}, r"unknown field `force`"),
    ({"solution.coordinator": [{"action": "walk_to"}]}, r"missing required field `target`"),
    ({"solution.coordinator": [{"action": "kick", "target": "moon"}]}, r"unknown target 'moon'"),
    ({"solution.coordinator": [{"action": "pass", "to": "teammate2"}]},
     r"pass to 'teammate2', but the problem has 1 teammates"),
    ({"solution.teammates": []}, r"solution.teammates has 0 action lists, expected one per problem"),
    ({"solution.coordinator": [{"action": "wait", "seconds": -1}]}, r"wait.seconds must be"),
    ({"id": "c1"}, r"duplicate case id 'c1' \(cases 0 and 1\)"),
    ({"id": 7}, r"cases\[1\] id: Expected `str`, got `int`"),
    ({"metric": {"ball": [0, 0], "coordinator": [0, 0, 0], "teammates": [], "opponents": []}},
     r"metric has 0 teammates and 0 opponents, the problem 1 and 2"),
])
def test_bad_cases_name_the_case_and_field(tmp_path, change, expected):
    path = write(tmp_path, with_case(**change))
    with pytest.raises(QcbrError, match=expected) as err:
        load_casebase(path)
    assert str(err.value).startswith(path + ": ")
    assert "\n" not in str(err.value)


def test_bad_files(tmp_path):
    with pytest.raises(QcbrError, match="cannot read"):
        load_casebase(str(tmp_path / "missing.json"))
    with pytest.raises(QcbrError, match="not valid JSON"):
        load_casebase(write(tmp_path, '{"format": "qcbr-casebase/1", "cases": ['))
    with pytest.raises(QcbrError, match="unknown format 'qcbr-casebase/5'"):
        load_casebase(write(tmp_path, {"format": "qcbr-casebase/5", "cases": []}))
    with pytest.raises(QcbrError, match="missing required field `cases`"):
        load_casebase(write(tmp_path, {"format": "qcbr-casebase/1"}))


def test_problem_files(tmp_path):
    ok = load_problem(write(tmp_path, {"problem": ISSUE_EXAMPLE["cases"][0]["problem"]}))
    assert ok.problem.opponents == ("l,c", "rf,f") and ok.metric is None
    with pytest.raises(QcbrError, match=r"problem.ball: unknown label 'ff'"):
        load_problem(write(tmp_path, {"problem": {"teammates": [], "ball": "ff", "opponents": []}}))


def test_too_many_objects_are_refused():
    with pytest.raises(QcbrError, match="at most 4"):
        Problem(teammates=("l,f",) * 5, ball="f,vc", opponents=())


def test_mirror_label():
    assert mirror_label("l,c") == "r,c" and mirror_label("rf,ft") == "lf,ft"
    assert mirror_label("f,vc") == "f,vc" and mirror_label("b,m") == "b,m"
    assert mirror_label("eq") == "eq" and mirror_label("goal") == "goal"


def test_mirror_agrees_with_the_geometry():
    """Reflecting the scene in y gives the labels mirror_label predicts."""
    for problem, scene in random_scenes(200, np.random.default_rng(4)):
        x, y, theta = scene.coordinator
        flipped = [eopra.label((x, -y, -theta), (px, -py))
                   for px, py in (scene.ball, *scene.teammates, *scene.opponents)]
        assert flipped == [mirror_label(n) for n in (problem.ball, *problem.teammates, *problem.opponents)]


def test_mirrored_case_and_metric():
    case = generate_casebase(1, np.random.default_rng(3)).cases[0]
    m = mirror_case(case)
    assert m.id == case.id + SUFFIX
    assert m.problem.ball == mirror_label(case.problem.ball)
    assert m.metric.ball == (case.metric.ball[0], -case.metric.ball[1])
    assert m.metric.coordinator[2] == -case.metric.coordinator[2]
    walk = Case(id="w", problem=case.problem,
                solution=Solution(coordinator=(WalkTo(target="lf,m"), Pass(to="teammate1")),
                                  teammates=((Wait(),),)))
    assert mirror_case(walk).solution.coordinator == (WalkTo(target="rf,m"), Pass(to="teammate1"))


labels = st.sampled_from(OBJECT_LABELS)


@settings(max_examples=50, deadline=None)
@given(st.lists(labels, max_size=4), labels, st.lists(labels, max_size=4),
       st.sampled_from(["walk_to", "kick", "turn"]), labels)
def test_mirroring_twice_is_the_identity(mates, ball, opps, action, target):
    act = {"walk_to": WalkTo, "kick": Kick, "turn": Turn}[action](target=target)
    case = Case(id="c", problem=Problem(teammates=tuple(mates), ball=ball, opponents=tuple(opps)),
                solution=Solution(coordinator=(act,), teammates=tuple((Wait(),) for _ in mates)))
    assert mirror_case(mirror_case(case)) == case


def test_augment_doubles_and_refuses_id_clashes():
    cb = generate_casebase(10, np.random.default_rng(5))
    doubled = augment(cb)
    assert len(doubled) == 20 and doubled.cases[:10] == cb.cases
    assert [c.id for c in doubled.cases[10:]] == [c.id + SUFFIX for c in cb.cases]
    with pytest.raises(QcbrError, match="mirroring would create case id"):
        augment(doubled)


def test_generator_is_seeded_and_consistent():
    a = generate_casebase(40, np.random.default_rng(9), teammates=2, opponents=1)
    b = generate_casebase(40, np.random.default_rng(9), teammates=2, opponents=1)
    assert a == b
    assert a != generate_casebase(40, np.random.default_rng(10), teammates=2, opponents=1)
    for case in a.cases:
        assert case.problem.shape == (2, 1)
        assert case.metric.problem() == case.problem  # labels come from the metric scene
        assert len(case.solution.teammates) == 2
