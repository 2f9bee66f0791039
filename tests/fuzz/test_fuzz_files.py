"""Bad files: compose files, scenarios and case bases, mutated at random from valid ones, are
loaded or refused with one line that names the file (never a traceback)."""

from __future__ import annotations

from pathlib import Path

import msgspec
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cross import compose
from qcbr.casebase_io import load_casebase
from qcbr.errors import QcbrError
from qcbr.generate import generate_casebase
from sim_bridge.scenario import ScenarioError, load_scenario

ROOT = Path(__file__).resolve().parents[2]
COMPOSE = (ROOT / "tests" / "cross" / "data" / "match_like.toml").read_text()
SCENARIO = (ROOT / "sim_bridge" / "scenarios" / "midfield.toml").read_text()
CASEBASE = msgspec.json.encode(generate_casebase(3, np.random.default_rng(1))).decode()


@st.composite
def mutated(draw, text: str) -> str:
    """``text`` with a few characters deleted, replaced or inserted."""
    chars = list(text)
    for _ in range(draw(st.integers(1, 4))):
        at = draw(st.integers(0, len(chars) - 1))
        what = draw(st.sampled_from(["delete", "replace", "insert"]))
        char = draw(st.sampled_from(list('"=[]{},.:-_0123456789abcnt \n') + ["1e999", "nan", "-1"]))
        if what == "delete":
            del chars[at]
        elif what == "replace":
            chars[at] = char
        else:
            chars.insert(at, char)
    return "".join(chars)


def _one_line(message: str, path: Path) -> None:
    assert "\n" not in message.strip() and str(path) in message


LOADERS = [
    ("compose.toml", COMPOSE, compose.load, compose.ComposeError),
    ("scenario.toml", SCENARIO, lambda p: load_scenario(str(p)), ScenarioError),
    ("casebase.json", CASEBASE, lambda p: load_casebase(str(p)), QcbrError),
]


@pytest.mark.parametrize("name,valid,load,error", LOADERS, ids=[item[0] for item in LOADERS])
def test_the_valid_files_load(tmp_path, name, valid, load, error):
    path = tmp_path / name
    path.write_text(valid)
    load(path)


@pytest.mark.parametrize("name,valid,load,error", LOADERS, ids=[item[0] for item in LOADERS])
def test_a_mutated_file_loads_or_is_refused_in_one_line_naming_it(tmp_path_factory, name, valid, load, error):
    folder = tmp_path_factory.mktemp("mutants")

    @settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
    @given(text=mutated(valid))
    def check(text):
        path = folder / name
        path.write_text(text)
        try:
            load(path)
        except error as exc:
            _one_line(str(exc), path)

    check()
