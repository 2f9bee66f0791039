"""Compose files: validation with one clear line, ``--set`` paths, expansion into processes."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cross import compose, compose_processes
from cross.cli import main
from cross.config import NUMERIC_ENV, free_port
from cross_harness import DATA, child_env

MATCH = DATA / "match_like.toml"
SHIPPED_MATCH = Path(__file__).resolve().parents[2] / "compose" / "match.toml"


def _argv_params(spec):
    return json.loads(spec.argv[spec.argv.index("--params-json") + 1])


def test_a_match_expands_into_the_simulator_then_one_process_per_robot_role():
    specs = compose_processes.processes(compose.load(MATCH))
    assert specs[0].name == "sim" and specs[0].exit_with and specs[0].forward_stdout
    assert specs[0].argv[1:3] == ["-m", "sim_bridge.bridge"]
    assert _argv_params(specs[0]) == {"mode": "lockstep", "trials": 10, "scenario": "two_vs_two", "seed": 1}
    names = [s.name for s in specs[1:]]
    assert len(names) == 4 * 6 and names[0] == "blue-1-vision" and names[-1] == "red-2-communication"
    by_name = {s.name: s for s in specs}
    assert by_name["blue-2-decision"].argv[1:7] == ["-m", "processes.decision", "--team", "blue", "--robot", "2"]
    assert _argv_params(by_name["red-1-decision"])["strategy"] == "goalie"
    assert _argv_params(by_name["red-2-control"])["kick_recover_s"] == 0.8
    assert "kick_recover_s" not in _argv_params(by_name["red-2-vision"])


def test_single_process_runs_the_roles_inside_the_simulator_that_hosts_them():
    specs = compose_processes.processes(compose.load(SHIPPED_MATCH, ["run.single_process=true"]))
    assert [s.name for s in specs] == ["sim"]
    units = json.loads(specs[0].argv[specs[0].argv.index("--units-json") + 1])
    assert len(units) == 24 and units[0]["module"] == "processes.vision"


def test_single_process_without_a_host_runs_the_roles_in_one_multirole_process_next_to_the_simulator():
    specs = compose_processes.processes(compose.load(MATCH, ["run.single_process=true"]))  # no process hosts them
    assert [s.name for s in specs] == ["sim", "roles"]
    assert "--units-json" not in specs[0].argv
    units = json.loads(specs[1].argv[specs[1].argv.index("--units-json") + 1])
    assert len(units) == 24 and specs[1].argv[1:3] == ["-m", "cross.multirole"]


def test_a_process_per_robot_runs_each_robots_roles_in_one_multirole_process_of_its_own():
    specs = compose_processes.processes(compose.load(MATCH, ['run.process_per="robot"']))
    assert [s.name for s in specs] == ["sim", "blue-1", "blue-2", "red-1", "red-2"]
    assert "--units-json" not in specs[0].argv
    for spec in specs[1:]:
        team, robot = spec.name.split("-")
        units = json.loads(spec.argv[spec.argv.index("--units-json") + 1])
        assert spec.argv[1:3] == ["-m", "cross.multirole"]
        assert [u["role"] for u in units] == ["vision", "localization", "decision", "planning", "control", "communication"]
        assert {(u["team"], u["robot"]) for u in units} == {(team, int(robot))}
        assert sorted(spec.beats.values()) == sorted(f"@cross/lv/{team}/{robot}/{u['role']}" for u in units)
    by_name = {s.name: s for s in specs}
    red_1 = json.loads(by_name["red-1"].argv[by_name["red-1"].argv.index("--units-json") + 1])
    assert {u["role"]: u["params"]["strategy"] for u in red_1}["decision"] == "goalie"
    # single_process puts every role in one process whatever process_per says
    single = compose_processes.processes(compose.load(MATCH, ['run.process_per="robot"', "run.single_process=true"]))
    assert [s.name for s in single] == ["sim", "roles"]


@pytest.mark.parametrize(
    "item, check",
    [
        ("trials=5", lambda c: c.params["trials"] == 5),
        ("blue.strategy=metric", lambda c: c.robots[0].params["strategy"] == "metric"),
        ("red.strategy=reactive", lambda c: [r.params["strategy"] for r in c.robots[1:]] == ["reactive"] * 2),
        ("sim.seed=7", lambda c: c.process[0].params["seed"] == 7),
        ("run.mode=realtime", lambda c: c.run.mode == "realtime"),
        ("run.restart.max_restarts=9", lambda c: c.run.restart.max_restarts == 9),
        ('zenoh.connect=["tcp/10.0.0.2:7447"]', lambda c: c.zenoh.connect == ["tcp/10.0.0.2:7447"]),
        ("robots.blue.robots=[1]", lambda c: c.robots[0].robots == [1]),
        ("process.sim.exit_with=false", lambda c: c.process[0].exit_with is False),
        ("robots.2.params.strategy=x", lambda c: c.robots[2].params["strategy"] == "x"),
        ("label=a b", lambda c: c.params["label"] == "a b"),
    ],
)
def test_set_overrides_the_field_its_dotted_path_names(item, check):
    assert check(compose.load(MATCH, [item]))


@pytest.mark.parametrize(
    "text, field",
    [
        ("[run]\nnmae = 'x'\n", "`$.run`"),  # unknown key
        ("[[robots]]\nteam = 'blue'\nroles = ['vision']\n", "robots"),  # missing field
        ("[run]\nmode = 'turbo'\n", "`$.run.mode`"),  # bad value
        ("[run.restart]\nmax_restarts = -1\n", "`$.run.restart.max_restarts`"),
        ("[[process]]\nname = 'sim'\n", "`$.process[0]`"),  # neither module nor command
        ("[[robots]]\nteam = 'sim'\nrobots = [1]\nroles = ['vision']\n", "`$.robots[0].team`"),
        ("[[robots]]\nteam = 'blue'\nrobots = [1]\nroles = ['a', 'b']\nmodule = 'x'\n", "`$.robots[0].module`"),
        ("[[robots]]\nteam = 'Blue'\nrobots = [1]\nroles = ['vision']\n", "`$.robots[0].team`"),
        ("[run\n", "not valid TOML"),
        ("[[process]]\nname = 'blue-1-vision'\ncommand = ['true']\n[[robots]]\nteam = 'blue'\nrobots = [1]\n"
         "roles = ['vision']\n", "`$.process[0].name`"),  # the name of a role's process
        ("[[process]]\nname = 'blue-1'\ncommand = ['true']\n[[robots]]\nteam = 'blue'\nrobots = [1]\n"
         "roles = ['vision']\n", "`$.process[0].name`"),  # the name of a robot's process
        ("[run]\nprocess_per = 'team'\n", "`$.run.process_per`"),  # bad value
    ],
)
def test_a_bad_compose_file_is_one_line_naming_file_and_field_with_exit_code_2(tmp_path, capsys, text, field):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert main(["launch", str(path), "--set", f'run.folder="{tmp_path}/runs"']) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"error: {path}") and field in err
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize(
    "item, words",
    [("novalue", "KEY=VALUE"), ("process.nosuch.module=x", "no [[process]] entry"), ("run.name.x=1", "not inside a table")],
)
def test_a_bad_set_is_one_line(capsys, item, words):
    assert main(["launch", str(MATCH), "--set", item]) == 2
    assert words in capsys.readouterr().err


def test_the_cli_exits_2_without_a_traceback_for_a_missing_file(tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "cross.cli", "launch", str(tmp_path / "none.toml")],
        env=child_env(), capture_output=True, text=True, timeout=60,
    )
    assert done.returncode == 2
    assert done.stderr == f"error: {tmp_path / 'none.toml'}: no such compose file\n"


def test_a_value_can_name_another_setting_which_is_read_after_the_overrides(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(
        '[[process]]\nname = "sim"\nmodule = "m"\nparams = { tags = { strategy = "${blue.strategy}" } }\n'
        '[[robots]]\nteam = "blue"\nrobots = [1]\nroles = ["decision"]\nparams = { strategy = "qcbr" }\n'
    )
    assert compose.load(path).process[0].params["tags"] == {"strategy": "qcbr"}
    assert compose.load(path, ["blue.strategy=metric"]).process[0].params["tags"] == {"strategy": "metric"}
    with pytest.raises(compose.ComposeError, match="names no single value"):
        compose.load(path, ["sim.tags.other=${red.strategy}"])


def test_forwarded_results_are_key_value_text_unless_json_is_asked():
    import io

    from cross.manager import HumanLines

    out = io.StringIO()
    lines = HumanLines(out)
    lines.write('{"trial": 0, "outcome": "goal"}\n')
    lines.write("not json\n")
    lines.write('{"trial": 1, "errors": {"flips": 0, "loc_err_m": {"median": 0.1}}}\n')
    assert out.getvalue() == ('trial=0 outcome=goal\nnot json\n'
                              'trial=1 errors={"flips":0,"loc_err_m":{"median":0.1}}\n')


def test_launches_of_the_same_second_get_run_folders_of_their_own(tmp_path):
    from cross.manager import make_run_folder

    match = compose.load(Path("compose/match.toml"), [f"run.folder={json.dumps(str(tmp_path / 'runs'))}"])
    folders = [make_run_folder(match) for _ in range(3)]  # well within one second
    assert len(set(folders)) == 3 and all(f.is_dir() for f in folders)


@pytest.mark.parametrize("setting, at, value", [
    ("run.restart.backoff_cap_s=1e400", "$.run.restart.backoff_cap_s", "inf"),
    ("run.restart.window_s=nan", "$.run.restart.window_s", "nan"),
    ("run.stop_timeout_s=-1", "$.run.stop_timeout_s", "-1"),
    ("trials=-1", "$.params.trials", "-1"),
    ("run.folder=/proc/x", "$.run.folder", "/proc/x"),
    ('sim.seed="abc"', "$.process[0].params.seed", "'abc'"),
    ("sim.seed=99999999999999999999999", "$.process[0].params.seed", "99999999999999999999999"),
    ("sim.scenario=nope", "$.process[0].params.scenario", "nope"),
    ("sim.vision_noise=nan", "$.process[0].params.vision_noise", "nan"),
    ("sim.vision_noise=-1", "$.process[0].params.vision_noise", "-1"),
    ("sim.perception=bogus", "$.process[0].params.perception", "bogus"),
    ("sim.perception_scale=11", "$.process[0].params.perception_scale", "11"),
    ("sim.tick_deadline_s=0", "$.process[0].params.tick_deadline_s", "0"),
    ('sim.absent="red/*"', "$.process[0].params.absent", "red/*"),
    ("sim.record_dir=/proc/nope", "$.process[0].params.record_dir", "/proc/nope"),
    # the roles' parameters, checked by processes.params_check before any role starts
    ("blue.strategy=nonsense", "$.robots[0].params.strategy", "nonsense"),
    ("blue.max_speed_mps=1", "$.robots[0].params.max_speed_mps", "max_speed_mps"),
    ("robots.blue.role_params.localization.bogus=1", "$.robots[0].role_params.localization.bogus", "bogus"),
    ('robots.blue.role_params.localization.adaptive="x"', "$.robots[0].role_params.localization.adaptive", "bool"),
    ("robots.blue.role_params.kicker.speed=1", "$.robots[0].role_params", "kicker"),
    ('robots.blue.params.team_robots="x"', "$.robots[0].params.team_robots", "array"),
    ("robots.blue.params.strategy_params.threshold=7", "$.robots[0]", "7"),
])
def test_a_launch_refuses_bad_settings_before_it_starts_anything(tmp_path, setting, at, value):
    runs = tmp_path / "runs"
    folder = [] if setting.startswith("run.folder") else ["--set", f"run.folder={json.dumps(str(runs))}"]
    started = time.monotonic()
    done = subprocess.run(
        [sys.executable, "-m", "cross.cli", "launch", str(SHIPPED_MATCH), "--set", "trials=2", "--set", setting,
         "--set", f'zenoh.listen=["tcp/127.0.0.1:{free_port()}"]', *folder],
        env=child_env(), capture_output=True, text=True, timeout=60)
    elapsed_s = time.monotonic() - started
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and done.stderr.startswith(f"error: {SHIPPED_MATCH}: "), done.stderr
    assert f"at `{at}`" in done.stderr and value in done.stderr, done.stderr
    assert done.stdout == ""
    assert not runs.exists(), "a refused launch made its run folder (and so might have spawned)"
    assert elapsed_s < 5.0, f"refused after {elapsed_s:.1f} s"


@pytest.mark.parametrize("settings, says", [
    # the tag refers to a team the file no longer has
    (['robots.0.team="red"'], "'${blue.strategy}' names no single value: no [[robots]] team or [[process]] is named 'blue' "
                              "- at `$.process[0].params.tags.strategy`"),
    # a team of two entries that play different strategies
    (["sim.tags.red=${red.strategy}"], "'${red.strategy}' names no single value: the entries it names differ "
                                       "('goalie', 'defender') - at `$.process[0].params.tags.red`"),
])
def test_a_reference_that_names_no_single_value_says_why_and_where(settings, says):
    with pytest.raises(compose.ComposeError) as refused:
        compose.load(SHIPPED_MATCH, settings)
    assert str(refused.value) == f"{SHIPPED_MATCH}: {says}"


def test_a_wildcard_in_a_set_path_is_refused_not_kept_as_a_param():
    with pytest.raises(compose.ComposeError, match=r"--set '\*\.strategy=reactive': no wildcards"):
        compose.load(SHIPPED_MATCH, ["*.strategy=reactive"])
    with pytest.raises(compose.ComposeError, match="no wildcards"):
        compose.load(SHIPPED_MATCH, ["robots.*.params.strategy=reactive"])


@pytest.mark.parametrize("runtime", ["compact", "zenoh"])
def test_children_hold_numpy_at_one_instruction_set_on_either_zenoh_runtime(runtime):
    """Every child gets NUMERIC_ENV, so a seeded trial computes alike on AVX-512 and AVX2 hosts."""
    loaded = compose.load(SHIPPED_MATCH, [f"zenoh.node_runtime={runtime}"])
    env = compose.node_runtime_env(loaded)
    assert env["NPY_DISABLE_CPU_FEATURES"] == NUMERIC_ENV["NPY_DISABLE_CPU_FEATURES"]
    assert "X86_V4" in env["NPY_DISABLE_CPU_FEATURES"].split()
    assert env["OPENBLAS_CORETYPE"] == "Haswell" and env["OPENBLAS_NUM_THREADS"] == "1"
    assert ("ZENOH_RUNTIME" in env) == (runtime == "compact")
