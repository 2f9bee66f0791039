"""``python -m processes casebase``: the case base a strategy plays with, as a qcbr-casebase file."""

import subprocess
import sys

from processes.strategies.playbook import casebase
from qcbr.casebase_io import load_casebase


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "processes", "casebase", *args], capture_output=True, text=True,
                          timeout=60)


def test_the_exported_case_base_is_the_one_the_strategy_builds(tmp_path):
    for frame, anchor in (("attack", "ball"), ("body", "coordinator")):
        out = tmp_path / f"{frame}.json"
        done = run("--frame", frame, "--anchor", anchor, "--out", str(out))
        assert done.returncode == 0, done.stderr
        assert load_casebase(str(out)) == casebase(frame=frame, anchor=anchor)
    assert load_casebase(str(tmp_path / "attack.json")) != load_casebase(str(tmp_path / "body.json"))


def test_a_missing_situations_file_is_one_line_and_exit_2(tmp_path):
    done = run("--situations", str(tmp_path / "none.toml"), "--out", str(tmp_path / "cb.json"))
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "none.toml: cannot be read" in done.stderr
    assert not (tmp_path / "cb.json").exists()
