"""What a cell's launch asks of the compose file: the settings land where the processes read them."""

from pathlib import Path

from cross.compose import load
from experiment.casebase import write_situations
from experiment.run import Cell, Plan, cells, launch_command, missing_runs
from experiment.results import TrialLog, TrialRecord

MATCH = Path(__file__).parents[2] / "compose" / "match.toml"


def resolved(command: list[str]):
    sets = [command[i + 1] for i, arg in enumerate(command) if arg == "--set"]
    return load(command[command.index("launch") + 1], sets)


def test_a_cells_settings_reach_the_bridge_and_the_blue_decisions(tmp_path):
    situations, size = write_situations(tmp_path, 200, seed=1)
    plan = Plan(compose=MATCH, out=tmp_path, scenarios=["wing"], strategies=["metric"], trials=10, seed=9)
    cell = Cell("wing", "metric", 2.5, size, situations)
    command = launch_command(plan, cell, range(3, 7), 17001, "tcp/127.0.0.1:17002", tmp_path / "rec")
    compose = resolved(command)
    sim = next(p for p in compose.process if p.name == "sim")
    assert {k: sim.params[k] for k in ("scenario", "seed", "first_trial", "vision_noise", "record_dir")} == {
        "scenario": "wing", "seed": 9, "first_trial": 3, "vision_noise": 2.5, "record_dir": str(tmp_path / "rec")}
    assert compose.params["trials"] == 4
    assert compose.zenoh.listen == ["tcp/127.0.0.1:17001"] and compose.zenoh.connect == ["tcp/127.0.0.1:17002"]
    assert compose.run.folder == str(tmp_path / "runs") and not compose.run.single_process
    (blue,) = [r for r in compose.robots if r.team == "blue"]
    assert blue.params["strategy"] == "metric"
    assert blue.params["strategy_params"] == {"situations": str(situations)}
    assert all("strategy_params" not in r.params for r in compose.robots if r.team == "red")


def test_a_cell_s_role_parameter_reaches_that_role_of_the_blue_robots_only(tmp_path):
    from cross.compose_processes import role_units

    plan = Plan(compose=MATCH, out=tmp_path, scenarios=["midfield"], strategies=["qcbr"], trials=2)
    cell = Cell("midfield", "qcbr:localization.adaptive=true:frame=body", 1.0, 56, None)
    compose = resolved(launch_command(plan, cell, range(0, 2), 17001, "tcp/127.0.0.1:17002", None))
    units = {(u["team"], u["robot"], u["role"]): u["params"] for u in role_units(compose)}
    assert units[("blue", 1, "localization")]["adaptive"] is True
    assert units[("blue", 2, "localization")]["adaptive"] is True
    assert "adaptive" not in units[("blue", 1, "vision")] and "adaptive" not in units[("red", 1, "localization")]
    assert units[("blue", 1, "decision")]["strategy_params"] == {"frame": "body"}  # the strategy's own stays its own


def test_a_bad_role_parameter_in_a_cell_is_refused_before_any_launch(tmp_path):
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-m", "experiment", "--strategies", "qcbr:localization.particles_min=0",
                           "--out", str(tmp_path / "out")], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and not (tmp_path / "out").exists()
    assert done.stderr.strip() == ("error: --strategies qcbr:localization.particles_min=0: localization parameters: "
                                   "Expected `int` >= 1 - at `localization.particles_min`")


def test_a_launch_the_preflight_would_refuse_is_refused_before_the_grid_and_its_launches_skip_the_check(tmp_path):
    """The runner makes the manager's parameter checks once per cell, before anything starts (here
    a red robot's parameter, which no option of the runner sets), and its launches say so."""
    import subprocess
    import sys

    bad = tmp_path / "match.toml"
    bad.write_text(MATCH.read_text().replace('params = { strategy = "goalie" }',
                                             'params = { strategy = "goalie", particles = 0 }'))
    done = subprocess.run([sys.executable, "-m", "experiment", "--compose", str(bad), "--scenarios", "midfield",
                           "--strategies", "reactive", "--trials", "1", "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and not (tmp_path / "out").exists()
    assert done.stderr.strip().startswith("error: midfield reactive") and "robots[1]" in done.stderr
    assert done.stderr.count("\n") == 1
    plan = Plan(compose=MATCH, out=tmp_path, scenarios=["midfield"], strategies=["reactive"], trials=1)
    assert launch_command(plan, cells(plan)[0], range(1), 17001, "tcp/127.0.0.1:17002", None)[-1] == "--checked"


def test_the_grid_pairs_strategies_and_runs_the_reactive_agent_once_per_noise(tmp_path):
    plan = Plan(compose=MATCH, out=tmp_path, scenarios=["midfield"], strategies=["qcbr", "metric", "reactive"],
                trials=5, vision_noises=[0.5, 1.0], casebase_sizes=[0, 300])
    grid = [(c.strategy, c.vision_noise, c.casebase_size) for c in cells(plan)]
    assert grid == [("qcbr", 0.5, 56), ("metric", 0.5, 56), ("reactive", 0.5, 56), ("qcbr", 0.5, 304),
                    ("metric", 0.5, 304), ("qcbr", 1.0, 56), ("metric", 1.0, 56), ("reactive", 1.0, 56),
                    ("qcbr", 1.0, 304), ("metric", 1.0, 304)]


def test_only_missing_trials_are_launched_in_contiguous_runs(tmp_path):
    plan = Plan(compose=MATCH, out=tmp_path, scenarios=["midfield"], strategies=["qcbr"], trials=8)
    (cell,) = cells(plan)
    log = TrialLog(tmp_path)
    for t in (0, 1, 4, 7):
        log.append(TrialRecord(scenario="midfield", strategy="qcbr", seed=1, trial=t, outcome="goal",
                               t_outcome_s=3.0, casebase_size=cell.casebase_size))
    assert missing_runs(log, cell, plan) == [range(2, 4), range(5, 7)]


def test_a_variant_cell_launches_its_strategy_with_the_parameters_it_names(tmp_path):
    plan = Plan(compose=MATCH, out=tmp_path, scenarios=["wing"], strategies=["qcbr:frame=body:commit=false"], trials=2)
    (cell,) = [c for c in cells(plan)]
    assert cell.strategy == "qcbr:frame=body:commit=false" and cell.casebase_size == 56
    (blue,) = [r for r in resolved(launch_command(plan, cell, range(0, 2), 17001, "tcp/127.0.0.1:17002", None)).robots
               if r.team == "blue"]
    assert blue.params["strategy"] == "qcbr"
    assert blue.params["strategy_params"] == {"frame": "body", "commit": False}


def test_a_scenario_given_as_a_file_is_launched_from_the_file_and_recorded_by_its_name(tmp_path):
    scene = tmp_path / "mine.toml"
    scene.write_text((MATCH.parents[1] / "sim_bridge" / "scenarios" / "wing.toml").read_text()
                     .replace('name = "wing"', 'name = "my-wing"'))
    plan = Plan(compose=MATCH, out=tmp_path, scenarios=[str(scene)], strategies=["reactive"], trials=3)
    (cell,) = cells(plan)
    assert (cell.scenario, cell.source) == ("my-wing", str(scene))
    sim = next(p for p in resolved(launch_command(plan, cell, range(0, 3), 17001, "tcp/127.0.0.1:17002", None)).process
               if p.name == "sim")
    assert sim.params["scenario"] == str(scene)
    # the bridge reports the scene by its name: that is what a result line is matched with
    from experiment.run import result_of
    line = '{"trial": 0, "outcome": "goal", "t_outcome_s": 9.0, "scenario": "my-wing", "seed": 1}'
    assert result_of(line, cell, 1) is not None
    log = TrialLog(tmp_path)
    log.append(TrialRecord(scenario="my-wing", strategy="reactive", seed=1, trial=0, outcome="goal", t_outcome_s=9.0,
                           casebase_size=cell.casebase_size))
    assert [list(r) for r in missing_runs(log, cell, plan)] == [[1, 2]]


def test_the_plan_s_role_parameters_reach_every_cell_and_name_its_scene(tmp_path):
    from cross.compose_processes import role_units
    from experiment.results import scene_of, trial_key

    plan = Plan(compose=MATCH, out=tmp_path, scenarios=["midfield"], strategies=["qcbr", "reactive:localization.robust=false"],
                trials=2, roles="localization.robust=true:localization.camera_latency_ticks=1")
    qcbr, reactive = cells(plan)
    units = {c.strategy: {(u["team"], u["robot"], u["role"]): u["params"]
                          for u in role_units(resolved(launch_command(plan, c, range(2), 17001, "tcp/127.0.0.1:17002", None)))}
             for c in (qcbr, reactive)}
    blue = units["qcbr"][("blue", 2, "localization")]
    assert (blue["robust"], blue["camera_latency_ticks"]) == (True, 1)
    assert units["reactive:localization.robust=false"][("blue", 1, "localization")]["robust"] is False  # the cell's wins
    assert "robust" not in units["qcbr"][("red", 1, "localization")]
    record = TrialRecord(scenario="midfield", strategy="qcbr", seed=1, trial=0, outcome="goal", t_outcome_s=3.0,
                         casebase_size=qcbr.casebase_size, roles=qcbr.roles)
    assert trial_key(record) == qcbr.key(1, 0)
    assert scene_of(record) == "midfield+localization.robust=true:localization.camera_latency_ticks=1"
