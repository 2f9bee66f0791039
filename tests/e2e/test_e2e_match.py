"""Whole matches through ``cross launch``: real role processes, real zenoh on a free loopback port,
the real PyBullet bridge, lockstep."""

from __future__ import annotations

import signal
import time

import pytest

from cross import keys
from e2e_launch import DATA, run_launch, truth_digest
from experiment.launch import launch

# Seeded trials chosen from runs of the current roles (midfield, seed 1): the first trial of
# empty_goal.toml is a goal after 8.75 s; the first of no_goalie.toml is a short trial decided
# against the red defender (whatever its outcome, it must be the same in both modes).
GOAL_TRIAL = ("sim.seed=1", "sim.first_trial=1")
TWIN_TRIAL = ("sim.seed=1", "sim.first_trial=0")
# Strictly lockstep even on a loaded machine: no step or tick is ever taken at a deadline (which
# would make the play depend on timing); a stuck run ends at the test's timeout instead.
STRICT_LOCKSTEP = ("sync_deadline_s=60", "sim.tick_deadline_s=60")


def _only_result(launch) -> dict:
    assert launch.returncode == 0, launch.stderr[-3000:]
    assert len(launch.results) == 1, launch.results
    return launch.results[0]


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_qcbr_scores_against_an_absent_goalkeeper_with_every_role_in_its_own_process(tmp_path) -> None:
    with launch(DATA / "empty_goal.toml", [f'run.folder="{tmp_path / "runs"}"', *GOAL_TRIAL],
                stop_signal=signal.SIGTERM) as match:
        # While it plays: some role reads a robot's camera (the probe can see a reader), none the truth.
        camera = match.session.declare_publisher(keys.sim_key("blue", 1, "camera"))
        truth = match.session.declare_publisher(keys.SIM_TRUTH)
        deadline = time.monotonic() + 90.0
        while not camera.matching_status.matching and time.monotonic() < deadline and not match.ended:
            time.sleep(0.05)
        camera_read, truth_read = camera.matching_status.matching, truth.matching_status.matching
        camera.undeclare()
        truth.undeclare()
        finished = match.finish(timeout_s=200.0)
    result = _only_result(finished)
    assert camera_read, "no role subscribed to blue/1's camera within 90 s"
    assert not truth_read, "a role subscribes to cross/sim/truth"
    assert result["outcome"] == "goal", result
    assert (result["scenario"], result["seed"], result["trial"]) == ("midfield", 1, 1)
    assert "Traceback" not in finished.stderr


@pytest.mark.slow
@pytest.mark.timeout(400)
def test_a_seeded_trial_plays_the_same_in_multi_process_and_single_process_modes(tmp_path) -> None:
    # robot: each robot's roles in a process of its own; single: the roles inside the simulator's
    # process; beside: in one process next to it
    played = {}
    for mode, single, extra in (("multi", False, ()), ("robot", False, ('run.process_per="robot"',)),
                                ("single", True, ()), ("beside", True, ("process.sim.hosts_roles=false",))):
        record_dir = tmp_path / f"truth-{mode}"
        launch = run_launch(DATA / "no_goalie.toml", tmp_path / mode, *TWIN_TRIAL, *STRICT_LOCKSTEP, *extra,
                            f'sim.record_dir="{record_dir}"', single_process=single, timeout_s=140.0)
        result = _only_result(launch)
        assert result["deadline_misses"] == 0, result
        (recording,) = record_dir.glob("truth-*.jsonl")
        played[mode] = (result["outcome"], result["t_outcome_s"], truth_digest(recording))
        logs = {log.stem for log in (tmp_path / mode).glob("runs/*/*.log")} - {"manager"}
        assert len(logs) == {"multi": 19, "robot": 4, "single": 1, "beside": 2}[mode], logs  # 18 roles (3 robots), the simulator
    assert played["multi"] == played["robot"] == played["single"] == played["beside"]
