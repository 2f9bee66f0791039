"""The ``qcbr`` command line as a user runs it: real subprocesses, JSON contracts, exit codes."""

import json
import subprocess
import sys

import numpy as np
import pytest

from qcbr.casebase_io import save_casebase
from qcbr.cli.demo import FIG6_CASES, FIG6_PROBLEM
from qcbr.generate import generate_casebase


def qcbr(*args, check_rc=0):
    proc = subprocess.run([sys.executable, "-m", "qcbr", *map(str, args)], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == check_rc, proc.stderr
    return proc


def qcbr_json(*args):
    return json.loads(qcbr(*args, "--json").stdout)


@pytest.fixture
def fig6_files(tmp_path):
    cb = tmp_path / "fig6.json"
    save_casebase(FIG6_CASES, str(cb))
    problem = tmp_path / "problem.json"
    problem.write_text(json.dumps({"problem": {"teammates": list(FIG6_PROBLEM.teammates),
                                               "ball": FIG6_PROBLEM.ball,
                                               "opponents": list(FIG6_PROBLEM.opponents)}}))
    return str(cb), str(problem)


def test_relation_contract():
    out = qcbr_json("relation", "0,0,0", "0.3,0.5,1")
    assert out == {"label": "lf,c", "region": "lf", "distance": "c", "sector": 3, "opra": "3_13"}
    assert "opra" not in qcbr_json("relation", "0,0,0", "0.3,0.5")


def test_relation_takes_points_with_negative_coordinates_without_a_double_dash():
    from qcbr.eopra import label

    out = qcbr_json("relation", "-0.5,-1.2,-2.1", "-.3,0.4")
    assert out["label"] == label((-0.5, -1.2, -2.1), (-0.3, 0.4))


def test_cnd_contract():
    out = qcbr_json("cnd")
    assert out["labels"][0] == "eq" and len(out["labels"]) == 49 and out["max"] == 8
    assert len(out["matrix"]) == 49 and all(len(row) == 49 for row in out["matrix"])


def test_retrieve_contract(fig6_files):
    cb, problem = fig6_files
    out = qcbr_json("retrieve", "--casebase", cb, "--problem", problem)
    assert {"case", "fallback", "sim", "dist", "cost", "assignment", "ranking"} <= set(out)
    scores = (out["case"], out["fallback"], out["sim"], out["dist"], out["cost"])
    assert scores == ("case2", False, 1.0, 0, 0)
    assert out["assignment"] == {"teammates": [0], "opponents": [0, 1]}
    assert [r["id"] for r in out["ranking"]] == ["case2", "case3", "case1"]
    out = qcbr_json("retrieve", "--casebase", cb, "--problem", problem, "--threshold", "1",
                    "--matching", "fixed", "--top", "1")
    assert out["case"] == "case2" and len(out["ranking"]) == 1


def test_retrieve_falls_back(tmp_path, fig6_files):
    cb, _ = fig6_files
    far = tmp_path / "far.json"
    far.write_text(json.dumps({"problem": {"teammates": ["r,ft"], "ball": "b,ft",
                                           "opponents": ["b,ft", "b,ft"]}}))
    out = qcbr_json("retrieve", "--casebase", cb, "--problem", str(far))
    assert (out["case"], out["fallback"], out["sim"]) == ("reactive", True, None)
    assert out["solution"]["coordinator"][0] == {"action": "search_ball"}


def test_retrieve_metric(tmp_path):
    cb = tmp_path / "gen.json"
    base = generate_casebase(50, np.random.default_rng(2))
    save_casebase(base, str(cb))
    m = base.cases[3].metric
    problem = tmp_path / "p.json"
    problem.write_text(json.dumps({
        "problem": {"teammates": list(base.cases[3].problem.teammates), "ball": base.cases[3].problem.ball,
                    "opponents": list(base.cases[3].problem.opponents)},
        "metric": {"ball": m.ball, "coordinator": m.coordinator, "teammates": m.teammates,
                   "opponents": m.opponents}}))
    out = qcbr_json("retrieve", "--casebase", cb, "--problem", problem, "--method", "metric")
    assert out["case"] == "g4" and out["sim"] == pytest.approx(1.0)


@pytest.mark.parametrize("args, message", [
    (["--threshold", "2"], "threshold must be a number in [0, 1]"),
    (["--top", "-1"], "top must be a non-negative integer"),
    (["--method", "metric"], 'needs a "metric" scene'),
])
def test_retrieve_bad_parameters(fig6_files, args, message):
    cb, problem = fig6_files
    proc = qcbr("retrieve", "--casebase", cb, "--problem", problem, *args, check_rc=2)
    assert message in proc.stderr and proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr


def test_bad_files_give_one_line_and_exit_2(tmp_path, fig6_files):
    cb, problem = fig6_files
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"problem": {"teammates": [], "ball": "f,xx", "opponents": []}}))
    proc = qcbr("retrieve", "--casebase", cb, "--problem", str(bad), check_rc=2)
    assert proc.stderr == (f"qcbr retrieve: error: {bad}: problem.ball: unknown label 'f,xx' (expected "
                           "REGION,DISTANCE with REGION in f|lf|l|lb|b|rb|r|rf and DISTANCE in "
                           "vc|c|m|f|vf|ft; 'eq' is the coordinator itself)\n")
    doc = json.loads(open(cb).read())
    doc["cases"][2]["problem"]["opponents"] = ["l,c", "zz"]
    broken = tmp_path / "broken.json"
    broken.write_text(json.dumps(doc))
    proc = qcbr("casebase", "validate", str(broken), check_rc=2)
    assert f"{broken}: case 'case3' (cases[2]) problem.opponents[1]: unknown label 'zz'" in proc.stderr
    proc = qcbr("casebase", "stats", str(tmp_path / "none.json"), check_rc=2)
    assert "cannot read" in proc.stderr


def test_casebase_generate_stats_mirror_validate(tmp_path):
    gen, mirrored = tmp_path / "g.json", tmp_path / "m.json"
    assert qcbr_json("casebase", "generate", "--size", 30, "--seed", 4, "--teammates", 2,
                     "--out", gen)["cases"] == 30
    stats = qcbr_json("casebase", "stats", gen)
    assert stats["cases"] == 30 and stats["shapes"] == {"2x2": 30} and stats["with_metric"] == 30
    assert qcbr_json("casebase", "mirror", gen, "--out", mirrored)["written"] == 60
    assert qcbr_json("casebase", "validate", mirrored) == {"file": str(mirrored), "valid": True,
                                                           "cases": 60}
    qcbr("casebase", "generate", "--size", 0, "--out", gen, check_rc=2)
    qcbr("casebase", "mirror", mirrored, "--out", tmp_path / "again.json", check_rc=2)


def test_bench_retrieval_contract():
    out = qcbr_json("bench", "retrieval", "--sizes", "300,600", "--queries", 5)
    rows = out["results"]
    assert [r["size"] for r in rows] == [300, 600]
    for r in rows:
        assert r["qcbr_ms"] > 0 and r["metric_ms"] > 0 and r["reference_ms"] > 0
        assert r["bytes_per_case"] <= 16 and r["reference_agrees"] is True
    qcbr("bench", "retrieval", "--sizes", "10,x", check_rc=2)


def test_demo_explains_the_paper_example():
    out = qcbr("demo", "--size", 1000).stdout
    assert "case1: ball f,m, teammate lf,f, opponents lb,c, r,vf -> DistQ 6, SimQ 0.8125, CostQ 1" in out
    assert "retrieved: case2" in out and "without case2: case3" in out
    assert "faster" in out
