"""Recording a trial's truth and drawing it: the file reads back exactly, PNG and GIF are written."""

from __future__ import annotations

import subprocess
import sys

import pytest

from sim_bridge.recording import Header, RecordingError, TruthRecorder, read_recording, recording_path
from sim_bridge.scenario import load_scenario
from sim_bridge.standin import chase
from sim_bridge.trial import Trial

TICKS = 40


@pytest.fixture
def recorded(tmp_path):
    """A recording of 2 s of the midfield scenario; returns (path, the truths played)."""
    path = recording_path(tmp_path, "midfield", 3, 0)
    truths = []
    with Trial(load_scenario("midfield"), seed=3, trial=0) as trial, \
            TruthRecorder(path, Header(scenario="midfield", seed=3, trial=0, dt_s=0.05)) as recorder:
        obs = trial.reset()
        for _ in range(TICKS):
            recorder.truth(obs.truth)
            truths.append(obs.truth)
            obs = trial.step({key: chase(camera) for key, camera in obs.cameras.items()}, {})
        recorder.outcome("timeout", 2.0)
    return path, truths


def test_a_recording_reads_back_bit_for_bit(recorded):
    path, truths = recorded
    recording = read_recording(path)
    assert recording.truths == truths
    assert (recording.header.scenario, recording.header.seed, recording.header.trial) == ("midfield", 3, 0)
    assert recording.outcome is not None and recording.outcome.outcome == "timeout"


def test_a_file_that_is_not_a_recording_is_refused_with_its_line(tmp_path, recorded):
    path, _ = recorded
    lines = path.read_text().splitlines()
    broken = tmp_path / "broken.jsonl"
    broken.write_text("\n".join(lines[:3] + ['{"type": "truth", "truth": {"x": 1}}']) + "\n")
    with pytest.raises(RecordingError, match=rf"{broken}:4: "):
        read_recording(broken)
    headless = tmp_path / "headless.jsonl"
    headless.write_text("\n".join(lines[1:3]) + "\n")
    with pytest.raises(RecordingError, match="expected the header line first"):
        read_recording(headless)


@pytest.mark.parametrize("suffix, magic", [(".png", b"\x89PNG"), (".gif", b"GIF8")])
def test_replay_draws_png_strip_and_gif(recorded, tmp_path, suffix, magic):
    path, _ = recorded
    out = tmp_path / f"replay{suffix}"
    process = subprocess.run([sys.executable, "-m", "sim_bridge", "replay", str(path), "--out", str(out)],
                             capture_output=True, text=True, timeout=120)
    assert process.returncode == 0, process.stderr
    assert out.read_bytes()[:4] == magic


def test_replay_of_a_bad_file_is_one_line_and_exit_2(tmp_path):
    missing = tmp_path / "missing.jsonl"
    process = subprocess.run([sys.executable, "-m", "sim_bridge", "replay", str(missing), "--out", str(tmp_path / "x.png")],
                             capture_output=True, text=True, timeout=60)
    assert process.returncode == 2
    assert process.stderr.strip().splitlines()[-1].startswith(f"error: {missing}: cannot read")
