"""`tests/processes/world_build_probe.py` (docs/performance.md, "One physics client a launch"):
it builds a scene's trials on new clients and on one kept client, and prints both costs."""

from __future__ import annotations

from pathlib import Path

from script_run import figures, refusal

SCRIPT = Path(__file__).with_name("world_build_probe.py")


def test_the_probe_times_a_trial_s_start_on_a_new_and_on_a_kept_client() -> None:
    probe = figures(SCRIPT, "--rounds", "2", "--scenario", "wing")
    assert (probe["rounds"], probe["scenario"]) == (2, "wing")
    assert probe["new_client_cpu_ms"] > 0 and probe["kept_client_cpu_ms"] > 0


def test_bad_counts_are_refused_before_anything_starts() -> None:
    assert "--rounds" in refusal(SCRIPT, "--rounds", "0")


def test_an_unknown_scene_is_refused_before_anything_starts() -> None:
    assert "--scenario: nowhere" in refusal(SCRIPT, "--scenario", "nowhere")
