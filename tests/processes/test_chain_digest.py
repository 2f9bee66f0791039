"""`tests/processes/chain_digest.py` (docs/performance.md, "Cheaper steps"), the oracle that a
change of the steps' code changed no float: the same tree gives the same digest every time,
however fast the machine plays (its referee repeats by wall time once made two plays of one
tree differ in every run), and it refuses an unknown configuration."""

from __future__ import annotations

from pathlib import Path

from script_run import figures, refusal

SCRIPT = Path(__file__).with_name("chain_digest.py")


def test_two_plays_of_one_tree_give_one_digest() -> None:
    first, second = (figures(SCRIPT, "--only", "wing-0-kidsize") for _ in range(2))
    assert first["messages"] > 10000 and first["outcome"] is not None  # a real play was hashed
    assert first == second


def test_an_unknown_configuration_is_refused_before_anything_starts() -> None:
    assert "--only nowhere" in refusal(SCRIPT, "--only", "nowhere")
