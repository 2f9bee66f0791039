"""Localization's opt-in robustness (``robust`` and its four parts) on the synthetic kid-size
walk (:mod:`localization_harsh`: every post unidentified, misses while turning, latency, turn
slip, kicks, a noisy IMU), driving the step directly; each claim beside its positive control."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, strategies as st

from cross.config import ConfigError
from cross.messages import GoalpostPercept, Percepts
from cross.role import RoleContext
from localization_harsh import HarshWalk
from localization_walk import Walk, mirrored, pose_error, referee_placing
from processes.field import GOALPOSTS, HALF_LENGTH_M, HALF_WIDTH_M, to_robot
from processes.localization import Localization, LocalizationParams, make_role
from processes.localization_robust import OutlierGate, explained, heading_log_weight, paired_sides, seen_from_now
from processes.roles import params_of

ROBUST = LocalizationParams(robust=True)
START, PLACEMENT, KIDNAP_TO = (2.25, 0.3, 0.25), (2.0, 0.5, 0.0), (2.8, -1.6, 0.6)
SEEDS = range(8)


def started(params: LocalizationParams, seed: int, false_positive: float = 0.0):
    walk = HarshWalk(seed, START, false_positive=false_positive)
    loc = Localization("blue", 1, params)
    loc.step(referee=referee_placing("blue", 1, *PLACEMENT, trial=seed))
    return loc, walk


def kidnapped(params: LocalizationParams, seed: int, ticks: int, imu: bool = True):
    """The estimate and the truth ``ticks`` after a kidnap 2 m away (100 ticks into the walk)."""
    loc, walk = started(params, seed)
    for tick in range(100 + ticks):
        if tick == 100:
            walk.kidnap(KIDNAP_TO)
        inputs = walk.advance(tick)
        pose = loc.step(*(inputs if imu else inputs[:3]))
    return pose, tuple(walk.truth)


# --- the parts, alone ----------------------------------------------------------------------------

@given(st.floats(-HALF_LENGTH_M + 0.2, HALF_LENGTH_M - 0.2), st.floats(-HALF_WIDTH_M, HALF_WIDTH_M),
       st.floats(-math.pi, math.pi), st.sampled_from([0, 2]), st.booleans())
def test_a_pair_of_unidentified_posts_gets_the_sides_of_the_map(x, y, theta, goal, swapped) -> None:
    posts = [GOALPOSTS[goal], GOALPOSTS[goal + 1]][::-1 if swapped else 1]
    observed = np.array([to_robot((x, y, theta), px, py) for px, py, _ in posts])
    named = paired_sides(observed, np.zeros(2, dtype=int), 0.4)
    assert list(named) == [side for _, _, side in posts]


def test_posts_not_a_goal_apart_and_known_sides_are_left_alone() -> None:
    observed = np.array([(2.0, 1.0), (2.0, -0.5), (3.0, 0.0)])
    assert list(paired_sides(observed, np.array([0, 0, 0]), 0.4)) == [0, 0, 0]  # 1.5 and 1.1 m apart, not 2.6
    apart = np.array([(2.0, 1.3), (2.0, -1.3)])
    assert list(paired_sides(apart, np.array([0, 0]), 0.4)) == [1, -1]  # the control: a goal's width apart
    assert list(paired_sides(apart, np.array([-1, 0]), 0.4)) == [-1, 0]


@given(st.floats(-math.pi, math.pi), st.floats(0.0, 3.0), st.floats(0.01, 2.0), st.floats(0.0, 1.0))
def test_the_heading_weight_is_flat_within_the_tolerance_and_falls_beyond(heading, tolerance, sigma, step) -> None:
    offsets = np.array([0.0, tolerance / 2, tolerance, tolerance + step, tolerance + 2 * step])
    offsets = offsets[offsets <= math.pi]
    for sign in (1, -1):
        w = heading_log_weight(heading + sign * offsets, heading, tolerance, sigma)
        assert np.allclose(w[offsets <= tolerance], 0.0, atol=1e-9)
        assert np.all(np.diff(w) <= 1e-9) and np.all(w <= 0.0)


def test_the_gate_drops_unexplained_posts_until_patience_runs_out() -> None:
    gate = OutlierGate(gate_sigma=3.0, patience=2)
    explained, outlier = -0.5 * 2.0**2, -0.5 * 4.0**2  # 2 and 4 sigmas from the best particle
    frame = np.array([[explained, outlier], [explained, outlier]])  # 2 particles, 2 posts
    w = np.array([0.5, 0.5])
    assert list(gate.believed(frame, w)) == [True, False] and gate.rejected == 1
    assert list(gate.believed(frame, w)) == [True, False] and gate.rejected == 2
    assert list(gate.believed(frame, w)) == [True, True] and gate.rejected == 2  # third in a row: believed
    assert list(gate.believed(frame[:, :1], w)) == [True]  # explained again: the gate closes
    assert list(gate.believed(frame, w)) == [True, False] and gate.rejected == 3


def test_a_post_only_stray_particles_explain_is_not_predicted() -> None:
    stray = np.full((500, 1), -0.5 * 10.0**2)
    stray[0] = 0.0  # one particle of 500 sees it exactly where it is
    assert not explained(stray, np.full(500, 1 / 500), 3.0)[0]
    assert explained(stray, np.r_[0.5, np.full(499, 0.5 / 499)], 3.0)[0]  # the control: half the belief there


coordinate = st.floats(-5.0, 5.0)
pose = st.tuples(coordinate, coordinate, st.floats(-math.pi, math.pi))


@given(pose, pose, st.lists(st.tuples(coordinate, coordinate), min_size=1, max_size=4))
def test_a_delayed_frame_s_posts_are_moved_to_where_the_robot_sees_them_now(then, now, points) -> None:
    seen_then = np.array([to_robot(then, x, y) for x, y in points])
    seen_now = np.array([to_robot(now, x, y) for x, y in points])
    assert np.allclose(seen_from_now(seen_then, then, now), seen_now, atol=1e-9)


def test_the_latency_compensation_lowers_the_error_of_a_delayed_camera() -> None:
    def median_error(params: LocalizationParams) -> float:
        errors = []
        for seed in range(3):
            walk = HarshWalk(seed, START, latency_ticks=3)
            loc = Localization("blue", 1, params)
            loc.step(referee=referee_placing("blue", 1, *PLACEMENT, trial=seed))
            for tick in range(400):
                pose = loc.step(*walk.advance(tick))
                if tick >= 100:
                    errors.append(pose_error(pose, walk.truth)[1])
        return float(np.median(errors))  # of the heading
    # 0.080 -> 0.045 rad when written
    assert median_error(LocalizationParams(robust=True, camera_latency_ticks=3)) < 0.75 * median_error(ROBUST)


# --- the filter ----------------------------------------------------------------------------------

def test_unidentified_posts_give_the_truth_or_its_mirror_and_the_imu_picks_the_truth() -> None:
    without = [kidnapped(ROBUST, seed, 200, imu=False) for seed in SEEDS]
    at_truth = [pose_error(pose, truth)[0] < 0.5 for pose, truth in without]
    at_mirror = [pose_error(pose, mirrored(truth))[0] < 0.5 for pose, truth in without]
    assert all(t or m for t, m in zip(at_truth, at_mirror))
    assert any(at_mirror) and any(at_truth)  # the symmetric field: either, without the IMU
    with_imu = [kidnapped(ROBUST, seed, 200) for seed in SEEDS]
    assert all(pose_error(pose, truth)[0] < 0.5 for pose, truth in with_imu)


def test_the_imu_heading_term_alone_picks_the_truth_after_a_kidnap() -> None:
    """Without the guided resetting, whose lone-post poses take the IMU's heading too."""
    alone = LocalizationParams(unidentified_pairs=True, reject_outliers=True, imu_heading=True)
    assert all(pose_error(*kidnapped(alone, seed, 200))[0] < 0.5 for seed in SEEDS)
    without = LocalizationParams(unidentified_pairs=True, reject_outliers=True)
    assert any(pose_error(*kidnapped(without, seed, 200))[0] > 1.0 for seed in SEEDS)  # the control


def test_a_false_positive_post_is_rejected_counted_and_does_not_drag_the_estimate() -> None:
    def after_false_posts(params: LocalizationParams, seed: int) -> tuple[float, int]:
        loc, walk = started(params, seed)
        for tick in range(100):
            before = loc.step(*walk.advance(tick))
        for tick in range(100, 103):  # 1 m ahead, far from any post, in three frames running
            _, odometry, _, imu = walk.advance(tick)
            pose = loc.step(Percepts(tick=tick, goalposts=[GoalpostPercept(x_m=1.0, y_m=0.0)]), odometry, None, imu)
        return math.hypot(pose.x_m - before.x_m, pose.y_m - before.y_m), loc.gate.rejected

    for seed in range(4):
        moved, rejected = after_false_posts(ROBUST, seed)
        assert rejected == 3 and moved < 0.05  # the robot walks 0.0075 m meanwhile
        moved, rejected = after_false_posts(LocalizationParams(), seed)
        assert rejected == 0 and moved > 1.0  # the control: believed, they drag the default filter off


def test_false_positives_while_walking_do_not_drag_the_robust_filter() -> None:
    def p90(params: LocalizationParams) -> tuple[float, int]:
        errors, rejected = [], 0
        for seed in range(3):
            loc, walk = started(params, seed, false_positive=0.02)
            for tick in range(600):
                pose = loc.step(*walk.advance(tick))
                errors.append(pose_error(pose, walk.truth)[0])
            rejected += loc.gate.rejected
        return float(np.percentile(errors[100:], 90)), rejected
    robust, rejected = p90(ROBUST)
    assert robust < 0.3 and rejected > 0
    assert p90(LocalizationParams())[0] > 1.0  # the control: the default is dragged to the mirror or off


def test_after_a_kidnap_the_robust_filter_recovers_within_3_s_and_the_default_does_not() -> None:
    robust = [kidnapped(ROBUST, seed, 60) for seed in SEEDS]
    assert all(pose_error(pose, truth)[0] < 0.3 for pose, truth in robust)
    default = [kidnapped(LocalizationParams(), seed, 200) for seed in SEEDS]  # given 10 s, not 3
    assert sum(pose_error(pose, truth)[0] > 1.0 for pose, truth in default) >= 2


def test_the_guided_resetting_alone_recovers_the_true_pose_after_a_kidnap() -> None:
    """Its lone-post poses take the IMU's heading, so it does not inject the mirror image."""
    guided = LocalizationParams(guided_resetting=True)
    assert all(pose_error(*kidnapped(guided, seed, 60))[0] < 0.5 for seed in SEEDS)
    assert all(pose_error(*kidnapped(guided, seed, 200))[0] < 0.3 for seed in SEEDS)
    assert sum(pose_error(*kidnapped(LocalizationParams(), seed, 60))[0] > 1.0 for seed in SEEDS) >= 2


def test_today_s_camera_replays_the_default_to_the_bit() -> None:
    """With posts identified and no IMU, no false positive and no kidnap, nothing robust acts:
    no post is rejected, no pair to name, no heading to weigh, no injection."""
    def run(params: LocalizationParams) -> list[tuple[float, ...]]:
        walk = Walk(4, start=START)
        loc = Localization("blue", 1, params)
        loc.step(referee=referee_placing("blue", 1, *PLACEMENT))
        return [tuple(msg for msg in (p.x_m, p.y_m, p.theta_rad, p.spread_m))
                for p in (loc.step(*walk.advance(tick)) for tick in range(150))]
    assert run(ROBUST) == run(LocalizationParams())


def test_the_same_seed_gives_the_same_robust_run_and_another_seed_another() -> None:
    def run(seed: int) -> list[tuple[float, float, float]]:
        loc, walk = started(ROBUST, seed, false_positive=0.05)
        return [(p.x_m, p.y_m, p.theta_rad) for p in (loc.step(*walk.advance(t)) for t in range(150))]
    assert run(3) == run(3)
    assert run(3) != run(4)


# --- the parameters ------------------------------------------------------------------------------

def test_robust_turns_all_four_on_and_each_is_off_by_default() -> None:
    parts = ("unidentified_pairs", "imu_heading", "reject_outliers", "guided_resetting")
    assert not any(getattr(LocalizationParams(), name) for name in parts)
    assert all(getattr(params_of("localization", {"robust": True}, LocalizationParams), name) for name in parts)


def test_the_imu_is_read_only_when_used() -> None:
    assert set(make_role(RoleContext("blue", 1)).inputs) == {"percepts", "odometry"}
    robust = make_role(RoleContext("blue", 1, params={"robust": True}))
    assert set(robust.inputs) == {"percepts", "odometry", "imu"}
    assert robust.inputs["imu"].key.endswith("/imu")


@pytest.mark.parametrize("field, value", [
    ("imu_heading_sigma_rad", 0.0), ("imu_heading_tolerance_rad", -0.1), ("imu_heading_tolerance_rad", 3.2),
    ("outlier_gate_sigma", 0.0), ("outlier_patience", 0), ("pair_tolerance_m", 0.0),
    ("reset_uniform_share", 1.5), ("robust", "yes"), ("camera_latency_ticks", -1), ("camera_latency_ticks", 11),
])
def test_parameters_out_of_range_are_refused(field: str, value) -> None:
    with pytest.raises(ConfigError, match=field):
        params_of("localization", {field: value}, LocalizationParams)
    with pytest.raises(ConfigError, match=field):  # as a role parameter, before anything starts
        make_role(RoleContext("blue", 1, params={"robust": True, field: value}))


def test_guided_poses_are_as_many_as_asked_and_on_the_pitch() -> None:
    loc = Localization("blue", 1, LocalizationParams(guided_resetting=True, reset_uniform_share=0.5))
    loc.reset(5, (2.0, 0.5, 0.0))
    loc.imu_yaw = 0.0
    lone = np.array([(1.5, 0.5)])
    for share, sides in ((0.5, np.array([0])), (0.0, np.array([0]))):
        loc.p.reset_uniform_share = share
        poses = loc._guided_poses(101, lone, sides)
        assert poses.shape == (101, 3)
        assert np.all(np.abs(poses[:, 0]) <= HALF_LENGTH_M + 0.5) and np.all(np.abs(poses[:, 1]) <= HALF_WIDTH_M + 0.5)
    # no uniform share: each pose sees the post where it was seen, facing within the tolerance
    assert np.mean(np.abs(poses[:, 2]) <= loc.p.imu_heading_tolerance_rad + 0.2) > 0.95


@pytest.mark.slow
@pytest.mark.parametrize("scenario, strategy", [("midfield", "qcbr"), ("wing", "metric")])
def test_under_today_s_simulated_camera_robust_plays_the_frozen_trial(scenario: str, strategy: str) -> None:
    """A real trial, every robot's roles on the in-process bus, every robot's localization
    robust and reading the IMU: today's camera names every post and sees no false one, so
    nothing robust acts and the trial ends as frozen (tests/processes/test_frozen_trials.py).
    A gate of 0.1 sigma, rejecting real posts, changes both trials' ends (checked by hand)."""
    from frozen_play import FROZEN, play_frozen

    frozen = next(r for r in FROZEN if (r["scenario"], r["strategy"]) == (scenario, strategy))
    assert play_frozen(frozen, {"robust": True})[:2] == (frozen["outcome"], frozen["t_outcome_s"])
