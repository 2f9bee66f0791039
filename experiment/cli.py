"""``cross experiment``: run the strategy comparison on the distributed stack and report it.

Registered with the ``cross`` CLI through the entry-point group ``cross.commands``
(:func:`register`), and runnable as ``python -m experiment`` with the same options.
A bad option prints one ``error:`` line and exits with code 2; Ctrl-C stops the running launch,
keeps every finished trial and still writes the report of what is in (exit code 130).

Registering imports nothing beyond ``argparse``: every ``cross`` command builds its parser with
the registered subcommands, and must not pay for (or import) the simulator's side.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Sequence


STRATEGIES = ("qcbr", "qcbr-paper", "metric", "reactive")
DEFAULT_COMPOSE = Path("compose/match.toml")
# The packaged scenes (sim_bridge/scenarios/), training first; kept here so that registering the
# command reads no file.
SCENARIOS = ("midfield", "wing", "right-byline", "own-half", "edge-of-area")
TRAINING_SCENARIOS = SCENARIOS[:2]


def _list(kind: type, what: str):
    def parse(text: str) -> list:
        try:
            values = [kind(part) for part in text.split(",") if part.strip()]
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a comma-separated list of {what}, got {text!r}") from None
        if not values:
            raise argparse.ArgumentTypeError(f"expected at least one of {what}")
        return values
    return parse


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number of at least 1, got {text!r}")
    return value


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--trials", type=_positive, default=10, help="trials per cell (default 10)")
    p.add_argument("--scenarios", type=_list(str, "scenario names or files"), default=None,
                   help=f"comma-separated (default {','.join(SCENARIOS)}: the training scenes, then the test scenes; "
                        f"with --learn, {','.join(TRAINING_SCENARIOS)})")
    p.add_argument("--strategies", type=_list(str, "strategies"), default=list(STRATEGIES),
                   help="comma-separated, of qcbr,qcbr-paper,metric,reactive (default all four); NAME:KEY=VALUE[:...] "
                        "sets a strategy parameter, e.g. qcbr:frame=body for an ablation cell; "
                        "ROLE.KEY=VALUE sets a parameter of the blue robots' ROLE, e.g. "
                        "qcbr:localization.robust=true")
    p.add_argument("--vision-noise", type=_list(float, "numbers"), default=[1.0],
                   help="comma-separated vision noise scales, e.g. 0.5,1,2 (default 1)")
    p.add_argument("--perception", type=_list(str, "perception profiles"), default=["clean"],
                   help="comma-separated perception profiles of the simulator, of clean,kidsize,harsh "
                        "(default clean; docs/simulator.md)")
    p.add_argument("--roles", default="", metavar="ROLE.KEY=VALUE[:...]",
                   help="parameters of the blue robots' roles in every cell, the same for every strategy "
                        "(a shared improvement), e.g. localization.robust=true; part of each trial's scene")
    p.add_argument("--casebase-size", type=_list(int, "whole numbers"), default=[0],
                   help="comma-separated minimum case counts; the playbook's cases plus seeded "
                        "distractors (default 0: the playbook as shipped)")
    p.add_argument("--seed", type=int, default=1, help="the seed every strategy shares (default 1)")
    p.add_argument("--out", type=Path, default=Path("results"), help="output folder (default results/)")
    p.add_argument("--compose", type=Path, default=DEFAULT_COMPOSE,
                   help=f"the match's compose file (default {DEFAULT_COMPOSE})")
    p.add_argument("--single-process", action="store_true",
                   help="the simulator and all roles of a launch in one process (recorded in every trial and the report)")
    p.add_argument("--jobs", type=_positive, default=None,
                   help="launches run at once (default: the number of cores with --single-process, else 1: "
                        "with every role its own process, one launch already fills them)")
    p.add_argument("--no-plots", action="store_true", help="skip the plots and replay pictures")
    p.add_argument("--capture", type=Path, default=None, metavar="FILE",
                   help="add the scene of every adopted case retrieval (who decided, where everything was) "
                        "to the situations file FILE, with the play chosen: cases captured from play; "
                        "training scenes only")
    p.add_argument("--learn", type=_positive, default=None, metavar="N",
                   help="first train each case-based strategy's robots for N trials of the training scenes "
                        "on the training seed, their case bases learning (docs/learning.md), then evaluate "
                        "the snapshots frozen on --seed, beside the other strategies as they are")
    p.add_argument("--learn-every", type=_positive, default=50, metavar="K",
                   help="training trials per launch and per snapshot (default 50)")
    p.add_argument("--learn-eval-every", type=int, default=0, metavar="M",
                   help="evaluate the snapshot of every M training trials as well as the start and the end "
                        "(default 0: the start and the end only)")
    p.add_argument("--learn-seed", type=int, default=7, metavar="SEED",
                   help="the training trials' seed (default 7); must differ from --seed")


def register(subparsers) -> None:
    """The ``cross.commands`` entry point: adds ``cross experiment``."""
    p = subparsers.add_parser("experiment", help="compare qcbr, qcbr-paper, metric and reactive on the full stack")
    add_arguments(p)
    p.set_defaults(run=run)


def plan_of(args: argparse.Namespace):
    """The :class:`~experiment.run.Plan` the options describe; raises ConfigError,
    ComposeError or ScenarioError (one line) for a bad value."""
    from cross.compose import load
    from cross.config import ConfigError
    from experiment.run import Plan
    from sim_bridge.scenario import load_scenario

    for spec in args.strategies:
        _check_strategy(spec, learning_run=args.learn is not None)
    if any(n < 0 for n in args.vision_noise):
        raise ConfigError(f"--vision-noise: expected numbers >= 0, got {args.vision_noise}")
    _check_perceptions(args.perception)
    if any(n < 0 for n in args.casebase_size):
        raise ConfigError(f"--casebase-size: expected whole numbers >= 0, got {args.casebase_size}")
    if args.scenarios is None:
        args.scenarios = list(TRAINING_SCENARIOS if args.learn is not None else SCENARIOS)
    scenes = [load_scenario(name) for name in args.scenarios]
    if args.capture is not None:
        held_out = [s.name for s in scenes if s.group != "training"]
        if held_out:
            raise ConfigError(f"--capture: {', '.join(held_out)} is a test scene; cases are captured "
                              "from training scenes only")
        if not args.capture.parent.is_dir():
            raise ConfigError(f"--capture {args.capture}: its folder does not exist")
    if not args.compose.is_file():
        raise ConfigError(f"--compose {args.compose}: no such file")
    match = load(args.compose)
    sim = next((p for p in match.process if p.name == "sim"), None)
    if sim is None or not sim.forward_stdout or not any(r.team == "blue" for r in match.robots):
        raise ConfigError(f"--compose {args.compose}: expected a [[process]] named 'sim' with "
                          "forward_stdout = true (the bridge) and a [[robots]] team 'blue'")
    if args.out.exists() and not args.out.is_dir():
        raise ConfigError(f"--out {args.out}: exists and is not a folder")
    if args.learn is not None:
        _check_learning(args, scenes)
    return Plan(compose=args.compose.resolve(), out=args.out.resolve(), scenarios=list(dict.fromkeys(args.scenarios)),
                strategies=list(dict.fromkeys(args.strategies)), trials=args.trials, seed=args.seed,
                vision_noises=list(dict.fromkeys(args.vision_noise)),
                perceptions=list(dict.fromkeys(args.perception)), roles=_roles(args.roles),
                casebase_sizes=list(dict.fromkeys(args.casebase_size)), single_process=args.single_process,
                jobs=args.jobs or default_jobs(args.single_process), capture=None if args.capture is None else args.capture.resolve())


def _check_learning(args: argparse.Namespace, scenes) -> None:
    """ConfigError unless ``--learn`` can run as asked: case-based strategies, training scenes,
    and an evaluation seed that is not the training seed."""
    from cross.config import ConfigError
    from experiment.strategy_cells import parse_strategy

    if len(args.perception) > 1 or len(args.vision_noise) > 1 or len(args.casebase_size) > 1:
        raise ConfigError("--learn: give one --perception, one --vision-noise and one --casebase-size")
    if not any(parse_strategy(s)[0] in ("qcbr", "qcbr-paper", "metric") for s in args.strategies):
        raise ConfigError(f"--learn: {','.join(args.strategies)} has no case base to learn; give a case-based strategy")
    held_out = [s.name for s in scenes if s.group != "training"]
    if held_out:
        raise ConfigError(f"--learn: {', '.join(held_out)} is a test scene; robots learn on training scenes only")
    if args.learn_seed == args.seed:
        raise ConfigError(f"--learn-seed {args.learn_seed}: the training seed must differ from --seed, "
                          "the held-out evaluation seed")
    if args.learn_eval_every < 0:
        raise ConfigError(f"--learn-eval-every: expected a whole number >= 0, got {args.learn_eval_every}")
    if args.capture is not None:
        raise ConfigError("--learn: cannot be combined with --capture")


def default_jobs(single_process: bool) -> int:
    """Launches at once when ``--jobs`` is not given: one per core for single-process launches
    (each is one busy process), else one (its two dozen processes already fill the cores)."""
    return (os.cpu_count() or 1) if single_process else 1


def _check_perceptions(names: list[str]) -> None:
    """ConfigError unless every name is a perception profile of the simulator."""
    from cross.config import ConfigError
    from sim_bridge.perception import PerceptionError, resolve

    for name in names:
        try:
            resolve(name)
        except PerceptionError as exc:
            raise ConfigError(f"--{exc}") from None


def _check_strategy(spec: str, learning_run: bool = False) -> None:
    """ConfigError unless ``spec`` names a strategy of :data:`STRATEGIES` with valid parameters."""
    from cross.config import ConfigError
    from processes.decision import make_strategy
    from experiment.strategy_cells import parse_strategy, role_params_of, team_params_of

    try:
        name, params = parse_strategy(spec)
    except ValueError as exc:
        raise ConfigError(f"--strategies: {exc}") from None
    if name not in STRATEGIES:
        raise ConfigError(f"--strategies: unknown {name}; expected some of {','.join(STRATEGIES)}")
    own, roles = role_params_of(params)
    try:
        make_strategy(name, own)
        _check_team_params(name, team_params_of(params), learning_run)
    except ConfigError as exc:
        raise ConfigError(f"--strategies {spec}: {exc}") from None
    _check_role_params(f"--strategies {spec}", roles)


def _check_team_params(strategy: str, team: dict[str, dict], learning_run: bool) -> None:
    """ConfigError unless the blue team entry's own parameters of a cell are ones its decision
    role takes (``learning``, processes/learning.py); in a ``--learn`` run the runner gives each
    stream its folder."""
    import msgspec

    from cross.config import ConfigError
    from processes.decision import DecisionRoleParams

    if not team:
        return
    nested: dict = {}
    for group, values in team.items():  # dotted names (learning.policy.min_uses) as --set reads them
        for name, value in values.items():
            *path, last = [group, *name.split(".")]
            place = nested
            for part in path:
                place = place.setdefault(part, {})
            place[last] = value
    if learning_run and "learning" in nested:
        nested["learning"].setdefault("folder", ".")
    elif "learning" in nested and "folder" not in nested["learning"]:
        raise ConfigError("learning.* needs learning.folder=DIR (where the case bases are), "
                          "or --learn (the runner gives each stream its folder)")
    try:
        msgspec.convert({"strategy": strategy, **nested}, DecisionRoleParams)
    except msgspec.ValidationError as exc:
        raise ConfigError(str(exc)) from None


def _check_role_params(flag: str, roles: dict[str, dict]) -> None:
    """ConfigError unless every role parameter is one its role reads, with a value it takes: each
    role is built once here, so a bad one is refused before any launch."""
    import importlib

    from cross.config import ConfigError
    from cross.role import RoleContext
    from processes.params_check import check_robots_params

    try:
        check_robots_params(list(roles), {}, {}, roles)
        for role, values in roles.items():
            importlib.import_module(f"processes.{role}").make_role(RoleContext(team="blue", robot=1, params=values))
    except ValueError as exc:
        field = getattr(exc, "field", "").removeprefix("role_params.")
        raise ConfigError(f"{flag}: {exc}" + (f" - at `{field}`" if field else "")) from None


def _roles(spec: str) -> str:
    """``--roles``: ROLE.KEY=VALUE[:...] for the blue robots' roles in every cell, checked."""
    from cross.config import ConfigError
    from experiment.strategy_cells import parse_strategy, role_params_of

    if not spec:
        return ""
    try:
        own, roles = role_params_of(parse_strategy(f"all:{spec}")[1])
    except ValueError as exc:
        raise ConfigError(f"--roles: {exc}") from None
    if own:
        raise ConfigError(f"--roles {spec}: {', '.join(own)} is not ROLE.KEY of a role other than decision")
    _check_role_params(f"--roles {spec}", roles)
    return spec


def _layout(plan) -> str:
    """How the grid's launches ran the roles, in the report's words."""
    from cross.compose import load

    if plan.single_process:
        return "single-process"
    return f"one process per {load(plan.compose).run.process_per}"


def _commit() -> str:
    """The source's git commit, for the report (empty outside a git work tree)."""
    try:
        done = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10,
                              cwd=Path(__file__).parent)
    except OSError:
        return ""
    return done.stdout.strip() if done.returncode == 0 else ""


def run(args: argparse.Namespace) -> int:
    """``cross experiment``; returns the exit code."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from cross.compose import ComposeError
    from cross.config import ConfigError
    from cross.shutdown import Shutdown
    from experiment.run import Runner, done
    from sim_bridge.scenario import ScenarioError

    try:
        plan = plan_of(args)
    except (ConfigError, ComposeError, ScenarioError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    shutdown = Shutdown().install()
    console = Console(stderr=True)
    if args.learn is not None:
        return _learn(args, plan, shutdown, console)
    try:
        runner = Runner(plan, shutdown, errors=console.file)  # checks every cell's launch first
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  console=console) as progress:
        task = progress.add_task("starting", total=runner.planned(),
                                 completed=sum(done(runner.log, c, plan) for c in runner.grid))
        runner.on_trial = lambda record: progress.advance(task)
        runner.on_cell = lambda cell: progress.update(task, description=cell.label())
        try:
            runner.run()
        except ConfigError as exc:  # the runner's own session could not open, e.g. its port taken
            print(f"error: {exc}", file=sys.stderr)
            return 2
        except OSError as exc:  # a full disk: what was written stays, and a rerun goes on from it
            return _cannot_write(plan.out, exc)
    try:
        _report(plan, runner, console, plots=not args.no_plots)
    except OSError as exc:
        return _cannot_write(plan.out, exc)
    return 130 if shutdown else 0


def _learn(args: argparse.Namespace, plan, shutdown, console) -> int:
    """``--learn``: train, evaluate (:mod:`experiment.learn`), then the usual report with the
    learning curve."""
    from experiment import learn

    learn_plan = learn.LearnPlan(evaluation=plan, trials=args.learn, every=args.learn_every,
                                 eval_every=args.learn_eval_every, seed=args.learn_seed)
    try:
        runner, curve = learn.run(learn_plan, shutdown, on_chunk=console.print)
        _report(plan, runner, console, plots=not args.no_plots, learning=curve)
    except OSError as exc:
        return _cannot_write(plan.out, exc)
    return 130 if shutdown else 0


def _cannot_write(out: Path, error: OSError) -> int:
    print(f"error: {out}: {error.strerror or error}; the trials written so far are kept: make room and run "
          "the same command again to go on", file=sys.stderr)
    return 1


def _report(plan, runner, console, plots: bool, learning=None) -> None:
    """The report of everything in the output folder, with this run's plan and throughput:
    written, printed, and drawn unless ``plots`` is False; with a learning run's cells
    (:class:`experiment.learn.Learned`), its curve and case bases too."""
    import msgspec

    from experiment import learning_report, report
    from experiment.results import load_records

    records = load_records(plan.out)
    extra = {}
    if learning is not None:
        extra["learning"] = {"curve": learning_report.curve(records, learning.cells),
                             "bases": learning_report.final_bases(learning.folders),
                             "training_throughput": learning.training.figures()}
        shown = learning_report.names(learning.cells)
        records = [msgspec.structs.replace(r, strategy=shown.get(r.strategy, r.strategy)) for r in records]
    summary = {**report.summarise(records), **extra}
    summary["run"] = {"plan": msgspec.to_builtins(plan, enc_hook=str), "layout": _layout(plan), "commit": _commit(),
                      "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                      "throughput": runner.throughput.figures()}
    report.write(summary, plan.out)
    report.print_table(summary)
    if learning is not None:
        print("training " + learning.training.line())
    print(runner.throughput.line())
    if plots:
        from experiment import plots as pictures

        for line in pictures.draw_all(summary, plan.out):
            console.print(line)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m experiment``: the experiment's options, or ``bench ...`` for the match bench."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["bench"]:
        from experiment import bench

        return bench.main(argv[1:])
    top = argparse.ArgumentParser(prog="python -m experiment",
                                  description="Compare qcbr, qcbr-paper, metric and reactive on the full stack.")
    add_arguments(top)
    return run(top.parse_args(argv))
