"""Trials in a real PyBullet world: seeded determinism, lifecycle, absent robots."""

from __future__ import annotations

from sim_helpers import play, truth_hash

from cross.messages import Command
from sim_bridge.scenario import load_scenario
from sim_bridge.trial import Trial
from sim_bridge.world import connect

TICKS = 300  # 15 s of play


def test_same_seed_same_trajectory_bit_for_bit_and_another_seed_differs():
    scenario = load_scenario("midfield")
    hashes = []
    for seed in (7, 7, 8):
        with Trial(scenario, seed=seed, trial=3) as trial:
            observations = play(trial, TICKS)
            hashes.append(truth_hash(observations))
            moved = observations[-1].truth.ball.x_m != observations[0].truth.ball.x_m
            assert moved, "the stand-ins must play the ball for the hash to mean something"
    assert hashes[0] == hashes[1]
    assert hashes[0] != hashes[2]


def test_trial_number_changes_the_perturbation_but_not_the_nominal_placements():
    scenario = load_scenario("wing")
    with Trial(scenario, seed=1, trial=0) as first, Trial(scenario, seed=1, trial=1) as second:
        a, b = first.reset(), second.reset()
    assert a.truth.robots != b.truth.robots
    assert a.referee.placements == b.referee.placements
    nominal = {(p.team, p.robot): (p.x_m, p.y_m) for p in scenario.robots}
    for robot in a.truth.robots:
        x, y = nominal[robot.team, robot.robot]
        assert abs(robot.x_m - x) <= scenario.perturbation.position_m
        assert abs(robot.y_m - y) <= scenario.perturbation.position_m


def test_lifecycle_initial_playing_finished_and_the_world_stops_after_the_outcome(make_scenario):
    # a lone attacker that never touches the ball: the trial must time out at the limit
    scenario = make_scenario([("blue", 1, -3.0, 0.0, 3.14)], (3.0, 0.0), time_limit_s=2.0)
    with Trial(scenario, seed=0, trial=0, first_tick=100) as trial:
        observations = play(trial, 100, policy=lambda camera: Command())
        states = [obs.referee.state for obs in observations]
        assert states[0] == "initial" and set(states[1:-1]) == {"playing"} and states[-1] == "finished"
        last = observations[-1]
        assert (last.referee.outcome, last.referee.t_outcome_s) == ("timeout", 2.0)
        assert last.tick == 100 + 40 and observations[0].tick == 100
        assert trial.step({}, {}).truth == last.truth


def test_absent_robot_is_not_in_the_world_and_does_not_change_the_others_draws():
    scenario = load_scenario("midfield")
    with Trial(scenario, seed=5, trial=0) as full, Trial(scenario, seed=5, trial=0, absent=frozenset({"red/1"})) as short:
        a, b = full.reset(), short.reset()
    assert sorted(b.cameras) == ["blue/1", "blue/2", "red/2"]
    assert [r for r in a.truth.robots if r.team != "red" or r.robot != 1] == b.truth.robots
    assert a.truth.ball == b.truth.ball


def test_without_limbs_a_humanoid_is_its_torso_and_the_trial_plays_as_seeded():
    """``limbs=False`` (``sim.limbs``): no link but the colliding torso, nothing to pose, and a
    seeded trial still the same every time; with them, the six visual links."""
    scenario = load_scenario("midfield")
    hashes = []
    for limbs in (True, False, False):
        with Trial(scenario, seed=7, trial=3, limbs=limbs) as trial:
            observations = play(trial, TICKS)
            joints = {trial.world.client.getNumJoints(robot.body) for robot in trial.robots}
            assert joints == ({6} if limbs else {0})
            assert observations[-1].truth.ball.x_m != observations[0].truth.ball.x_m  # the ball was played
            hashes.append(truth_hash(observations))
    assert hashes[1] == hashes[2]


def test_a_trial_on_a_physics_client_kept_from_other_trials_plays_bit_for_bit_as_on_a_new_one():
    """The trial runner builds every trial's world on one client (``World(client)`` empties it):
    what the trials before left there, another scenario, limbs, a ball in motion, must not count."""
    midfield, wing = load_scenario("midfield"), load_scenario("wing")
    fresh = {}
    for limbs in (False, True):
        with Trial(midfield, seed=7, trial=3, limbs=limbs) as trial:
            fresh[limbs] = truth_hash(play(trial, TICKS))
    physics = connect()
    try:
        with Trial(wing, seed=2, trial=1, limbs=True, physics=physics) as before:
            play(before, 40)  # stopped mid-play: bodies, contacts and a moving ball left behind
        for limbs in (False, True, False):
            with Trial(midfield, seed=7, trial=3, limbs=limbs, physics=physics) as trial:
                assert truth_hash(play(trial, TICKS)) == fresh[limbs], f"limbs={limbs}"
        assert physics.getNumBodies() > 0, "the trial's world left its client open, for the next trial"
    finally:
        physics.disconnect()
