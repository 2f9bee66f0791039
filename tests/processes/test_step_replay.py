"""`tests/processes/step_replay.py` (docs/performance.md, "The ceiling"), the tool that counts one
part of the chain alone: a replay of a captured play is that part as it ran in the chain (the
same outputs, to the bit, for localization, vision and the simulator), a capture whose inputs
were changed is told apart, and bad arguments are refused before anything starts."""

from __future__ import annotations

import pickle
import subprocess
import sys
from pathlib import Path

import msgspec
import pytest

from script_run import figures, refusal

SCRIPT = Path(__file__).with_name("step_replay.py")


@pytest.fixture(scope="module")
def captured(tmp_path_factory) -> Path:
    """The bench trial's capture (``capture`` prints nothing: its file is what it makes)."""
    path = tmp_path_factory.mktemp("step-replay") / "capture.pkl"
    done = subprocess.run([sys.executable, str(SCRIPT), "capture", "--out", str(path)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    return path


@pytest.mark.parametrize("part", ["localization", "vision", "simulator"])
def test_a_replay_is_the_part_as_it_ran_in_the_chain(captured: Path, part: str) -> None:
    replayed = figures(SCRIPT, "replay", str(captured), "--part", part)
    assert replayed["calls"] > 200  # every robot's steps (or every tick) of a whole trial
    assert replayed["same_as_captured"] is True


def test_a_capture_with_other_inputs_is_told_apart(captured: Path, tmp_path: Path) -> None:
    play = pickle.loads(captured.read_bytes())
    steps = [i for i, (_, name, kind, _) in enumerate(play["roles"]) if name == "localization" and kind == "step"]
    key, name, kind, inputs = play["roles"][steps[len(steps) // 2]]
    odometry = inputs.odometry
    moved = msgspec.structs.replace(inputs, odometry=msgspec.structs.replace(odometry, x_m=odometry.x_m + 0.05))
    play["roles"][steps[len(steps) // 2]] = (key, name, kind, moved)
    changed = tmp_path / "changed.pkl"
    changed.write_bytes(pickle.dumps(play))
    assert figures(SCRIPT, "replay", str(changed), "--part", "localization")["same_as_captured"] is False


def test_bad_arguments_are_refused_before_anything_starts(tmp_path: Path) -> None:
    assert "--repeat" in refusal(SCRIPT, "replay", str(tmp_path / "none.pkl"), "--part", "vision", "--repeat", "0")
    assert "no capture" in refusal(SCRIPT, "replay", str(tmp_path / "none.pkl"), "--part", "vision")
    assert "--out" in refusal(SCRIPT, "capture", "--out", str(tmp_path / "missing" / "capture.pkl"))
    assert not (tmp_path / "missing").exists()
