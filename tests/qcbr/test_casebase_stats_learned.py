"""``qcbr casebase stats`` on a learned case base, through the real command: utility, origin, age,
and the cases used and failing most."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from qcbr.casebase_io import save_casebase, save_learned
from qcbr.credit import Credit, utility
from qcbr.generate import generate_casebase
from qcbr.learned import LearningPolicy, credit, keeping_reactive, learned, retain

ROOT = Path(__file__).resolve().parents[2]


def qcbr(*args):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "qcbr", *args], capture_output=True, text=True,
                          env=env, timeout=120)


def learned_file(tmp_path):
    rng = np.random.default_rng(3)
    lb = learned(generate_casebase(6, rng))
    for case_id, outcomes in (("g1", ["goal"] * 4), ("g2", ["lost"] * 6), ("g3", ["shot", "out"])):
        for outcome in outcomes:
            lb = credit(lb, case_id, outcome)
    lb, kept = retain(lb, generate_casebase(1, rng, prefix="r").cases[0], LearningPolicy())
    lb, merged = retain(lb, lb.cases.cases[4], LearningPolicy())
    lb = credit(lb, kept, "goal")
    path = tmp_path / "learned.json"
    save_learned(lb, str(path))
    return str(path), kept, merged


def test_stats_of_a_learned_file(tmp_path):
    path, kept, merged = learned_file(tmp_path)
    run = qcbr("casebase", "stats", path, "--json")
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    assert out["cases"] == 7
    learning = out["learning"]
    assert (learning["step"], learning["plays"], learning["credited"]) == (13, 13, 4)
    assert (learning["forgotten"], learning["evicted"]) == (0, 0)
    assert learning["origins"] == {"authored": 5, "retained": 1, "merged": 1} and merged == "g5"
    assert learning["utility"]["max"] == pytest.approx(utility(Credit(goal=4)))
    assert learning["utility"]["min"] == 0.0 and learning["age"] == {
        "min": 1.0, "q25": 13.0, "median": 13.0, "q75": 13.0, "max": 13.0}
    assert [r["id"] for r in learning["most_used"]] == ["g2", "g1", "g3", kept]
    assert [r["id"] for r in learning["most_failing"]] == ["g2", "g3"]
    assert learning["most_used"][0]["lost"] == 6 and learning["most_used"][0]["uses"] == 6


def test_human_form_of_a_learned_file(tmp_path):
    path, kept, _ = learned_file(tmp_path)
    run = qcbr("casebase", "stats", path)
    assert run.returncode == 0, run.stderr
    lines = run.stdout.splitlines()
    start = lines.index("learning: step 13, 13 plays credited to 4 cases; 0 cases forgotten, "
                        "0 evicted by the bound")
    assert lines[start + 1] == "origins: authored: 5, retained: 1, merged: 1"
    assert lines[start + 2].startswith("utility (Wilson lower bound): min 0.000 q25 0.000")
    assert lines[start + 3] == "age (learning steps): min 1 q25 13 median 13 q75 13 max 13"
    assert lines[start + 5] == "  g2 (authored, age 13): 6 uses (lost 6), utility 0.000"
    assert lines[start + 8] == f"  {kept} (retained, age 1): 1 uses (goal 1), utility 0.207"


def test_a_v1_file_has_no_learning_part(tmp_path):
    path = str(tmp_path / "v1.json")
    save_casebase(generate_casebase(5, np.random.default_rng(1)), path)
    run = qcbr("casebase", "stats", path, "--json")
    assert run.returncode == 0 and "learning" not in json.loads(run.stdout)
    assert "learning:" not in qcbr("casebase", "stats", path).stdout


def test_a_bad_record_is_one_line_and_exit_code_2(tmp_path):
    path, _, _ = learned_file(tmp_path)
    raw = json.loads(Path(path).read_text())
    raw["records"]["nobody"] = {"origin": "retained"}
    Path(path).write_text(json.dumps(raw))
    run = qcbr("casebase", "stats", path)
    assert run.returncode == 2 and run.stdout == ""
    assert run.stderr == f"qcbr casebase: error: {path}: records['nobody']: no case has this id\n"


def test_stats_count_the_scene_contexts_of_credit_in_context(tmp_path):
    lb = learned(generate_casebase(3, np.random.default_rng(4)))
    for context in ("ball f,c goal f,ft mates rf,m", "ball rf,c goal rf,ft mates l,m", None):
        lb = credit(lb, "g1", "goal", context)
    lb = credit(lb, "g2", "lost", "ball f,c goal f,ft mates rf,m")
    path = tmp_path / "ctx.json"
    save_learned(lb, str(path))
    out = json.loads(qcbr("casebase", "stats", str(path), "--json").stdout)["learning"]
    assert out["contexts"] == 2 and [(r["id"], r["contexts"]) for r in out["most_used"]] == [("g1", 2), ("g2", 1)]
    human = qcbr("casebase", "stats", str(path)).stdout
    assert "; credit in 2 scene contexts" in human and "  g1 (authored, age 4): 3 uses (goal 3) in 2 contexts," in human


def test_stats_weigh_a_shot_as_the_policy_says(tmp_path):
    path, _, _ = learned_file(tmp_path)  # g3: a shot and a ball out
    rows = {w: {r["id"]: r for r in json.loads(qcbr("casebase", "stats", path, "--json", *a).stdout)["learning"]["most_used"]}
            for w, a in ((0.5, ()), (0.0, ("--shot-weight", "0")))}
    assert rows[0.5]["g3"]["utility"] == pytest.approx(utility(Credit(shot=1, out=1)))
    assert rows[0.0]["g3"]["utility"] == 0.0 and rows[0.0]["g3"]["upper"] < rows[0.5]["g3"]["upper"]
    assert rows[0.0]["g1"]["utility"] == rows[0.5]["g1"]["utility"]  # no shot, no difference
    bad = qcbr("casebase", "stats", path, "--shot-weight", "2")
    assert bad.returncode == 2 and "--shot-weight: expected a number in [0, 1], got '2'" in bad.stderr


def test_the_reactive_plays_record_is_shown_apart_from_the_cases(tmp_path):
    lb = keeping_reactive(learned(generate_casebase(3, np.random.default_rng(5))))
    path = str(tmp_path / "reactive.json")
    save_learned(lb, path)
    assert qcbr("casebase", "stats", path).stdout.splitlines()[-1] == (
        "the reactive play (competes in the ranking): never played")
    for outcome in ("goal", "lost", "lost"):
        lb = credit(lb, "reactive", outcome)
    save_learned(lb, path)
    run = qcbr("casebase", "stats", path)
    assert run.returncode == 0, run.stderr
    assert "3 plays credited" not in run.stdout  # the cases' plays only
    assert run.stdout.splitlines()[-1] == (
        "the reactive play (competes in the ranking): 3 uses (goal 1, lost 2), utility 0.061")
    assert json.loads(qcbr("casebase", "stats", path, "--json").stdout)["learning"]["reactive"]["uses"] == 3
