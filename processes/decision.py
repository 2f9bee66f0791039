"""Decision: the strategy, chosen by name, and the coordinator election that attackers share.

Each step builds a :class:`Situation` (own percepts and pose, the teammates heard from, the
elected coordinator and this robot's assignment from it) and asks the strategy for an intent.

- Attacking strategies (``reactive``, ``qcbr``, ``qcbr-paper``, ``metric``) elect a coordinator among teammates
  (:mod:`processes.election`). Every robot uses its own claim of the previous tick, the age its
  teammates' claims have when they arrive, so all robots decide on the same claims.
- Opponent strategies (``goalie``, ``defender``) play alone.

A new trial announced by the referee resets the strategy and the election.

With ``learning`` in its parameters, a case-based strategy learns in play: its plays are judged
and its robot's own case base revised, grown and saved (:mod:`processes.learning`). Without it,
nothing of that runs, and every decision is what it was before learning existed.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Iterable, Mapping
from typing import Any, Literal

import msgspec

from cross import keys
from cross.config import ConfigError
from cross.messages import Assignment, Imu, Intent, Percepts, Pose, Referee, Retrieved, TeamState
from cross.role import Input, OnTick, Output, Role, RoleContext, same_tick
from cross.role_process import main
from processes.case_sharing import CaseShare
from processes.communication import TeamBoard, seen_ball_distance_m
from processes.election import Claim, Election
from processes.learning import Learner, LearningParams
from processes.roles import params_of
from processes.strategies.defender import Defender, DefenderParams
from processes.strategies.goalie import Goalie, GoalieParams
from processes.strategies.reactive import Reactive, ReactiveParams
from processes.strategies.situation import Situation


class DecisionParams(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    period_s: float = 0.05
    teammate_timeout_s: float = 2.0
    hysteresis_m: float = 0.3
    strategy_params: dict[str, Any] = {}  # the chosen strategy's own parameters


def _reactive(params: Mapping[str, Any]) -> Reactive:
    return Reactive(msgspec.convert(params, ReactiveParams))


def _goalie(params: Mapping[str, Any]) -> Goalie:
    return Goalie(msgspec.convert(params, GoalieParams))


def _defender(params: Mapping[str, Any]) -> Defender:
    return Defender(msgspec.convert(params, DefenderParams))


def _qcbr(params: Mapping[str, Any]):
    from processes.strategies.qcbr import make_qcbr  # builds the case base: only when chosen

    return make_qcbr(params)


def _qcbr_paper(params: Mapping[str, Any]):
    from processes.strategies.qcbr import make_qcbr_paper

    return make_qcbr_paper(params)


def _metric(params: Mapping[str, Any]):
    from processes.strategies.metric import make_metric

    return make_metric(params)


# The registry of strategies by name: the one place a strategy's name is written.
Factory = Callable[[Mapping[str, Any]], Any]
TEAM_FACTORIES: dict[str, Factory] = {"qcbr": _qcbr, "qcbr-paper": _qcbr_paper, "metric": _metric, "reactive": _reactive}
SOLO_FACTORIES: dict[str, Factory] = {"goalie": _goalie, "defender": _defender}
FACTORIES: dict[str, Factory] = {**TEAM_FACTORIES, **SOLO_FACTORIES}
TEAM_STRATEGIES = tuple(TEAM_FACTORIES)  # elect a coordinator among teammates
CASE_STRATEGIES = ("qcbr", "qcbr-paper", "metric")  # play cases: can learn them


def unlearnable(name: str, strategy=None) -> str | None:
    """Why strategy ``name`` (built as ``strategy``, when it is) cannot learn in play, or ``None``."""
    if name not in CASE_STRATEGIES:
        return f"strategy {name!r} has no case base to learn in: expected one of {'|'.join(CASE_STRATEGIES)}"
    if strategy is not None and getattr(strategy.p, "goal", False):
        # A retained case is built from the retrieval record, which carries no goal label.
        return "a strategy with goal = true cannot retain cases yet; learn with goal = false"
    return None
SOLO_STRATEGIES = tuple(SOLO_FACTORIES)  # play alone
StrategyName = Literal[tuple(FACTORIES)]  # type: ignore[valid-type]


def make_strategy(name: str, params: Mapping[str, Any] | None = None):
    """The strategy called ``name``; an unknown name or bad parameters raise ConfigError."""
    factory = FACTORIES.get(name)
    if factory is None:
        raise ConfigError(f"strategy {name!r} is unknown: expected one of {'|'.join(FACTORIES)}")
    try:
        return factory(params or {})
    except msgspec.ValidationError as exc:
        raise ConfigError(f"strategy {name!r} parameters: {exc}") from None


class Decision:
    """The decision role as a pure step.

    ``step(tick, percepts, pose, team, referee, imu)`` -> ``Intent``. ``team`` is the
    team-channel messages received since the last step (any team, any robot: the board keeps the
    relevant ones); ``referee`` the latest referee message, ``None`` meaning play (no referee in a
    test); ``imu`` tells whether this robot is down. ``reset()`` starts a new trial (the node
    shell calls it when the referee's trial changes).
    """

    def __init__(self, team: str, robot: int, strategy: str,
                 params: DecisionParams | None = None, learning: LearningParams | None = None,
                 team_robots: Iterable[int] = ()) -> None:
        self.team, self.robot = team, robot
        self.p = params or DecisionParams()
        self.strategy = make_strategy(strategy, self.p.strategy_params)
        self.learner = None
        if learning is not None:
            if (why := unlearnable(strategy, self.strategy)) is not None:
                raise ConfigError(f"learning: {why}")
            self.learner = Learner(self.strategy, team, robot, learning, team_robots)
        self.board = TeamBoard(team, robot, self.p.teammate_timeout_s, self.p.period_s)
        self.election = Election(self.p.hysteresis_m) if strategy in TEAM_STRATEGIES else None
        self.reset()

    def reset(self, referee: Referee | None = None) -> None:
        self.strategy.reset()
        if self.learner is not None:
            self.learner.reset(referee)
        if self.election is not None:
            self.election.reset()
        self.board.latest.clear()
        self.own_claim: Claim | None = None

    def step(self, tick: int, percepts: Percepts | None, pose: Pose | None,
             team: Iterable[TeamState] = (), referee: Referee | None = None,
             imu: Imu | None = None, shared: Iterable[CaseShare] = ()) -> Intent:
        if self.learner is not None:
            self.learner.receive(shared)
        self.board.update(team)
        teammates = self.board.teammates(tick)
        percepts = percepts or Percepts()

        coordinator = -1
        if self.election is not None:
            claims = [Claim(t.robot, t.ball_distance_m if t.ball_seen else math.inf, t.fallen) for t in teammates]
            claims.append(self.own_claim or Claim(self.robot))
            coordinator = self.election.step(claims)
        # The claim teammates will see from this robot next tick, made by the same rule.
        self.own_claim = Claim(self.robot, seen_ball_distance_m(percepts), bool(imu and imu.fallen))

        situation = Situation(
            team=self.team, robot=self.robot, tick=tick,
            playing=referee is None or referee.state == "playing",
            percepts=percepts, pose=pose, teammates=teammates, coordinator=coordinator,
            assignment=self._assignment(teammates, coordinator),
        )
        chosen = self.strategy.decide(situation)
        if self.learner is not None:
            self.learner.observe(situation, chosen, referee)
        chosen.coordinator = coordinator
        return chosen

    def _assignment(self, teammates: list[TeamState], coordinator: int) -> Assignment | None:
        """What the coordinator last told this robot, if anything."""
        for t in teammates:
            if t.robot == coordinator:
                return next((a for a in t.assignments if a.robot == self.robot), None)
        return None


class DecisionRoleParams(msgspec.Struct, kw_only=True):
    """The decision process's parameters (compose: the team entry's params)."""

    strategy: StrategyName = "reactive"
    team_robots: list[int] = []  # every robot of this team in the launch, this one included
    mode: Literal["lockstep", "realtime"] = "lockstep"
    team_deadline_s: float = 1.0  # how long a lockstep step waits for a silent teammate
    learning: LearningParams | None = None  # absent: no learning (processes/learning.py)

    def __post_init__(self) -> None:
        if self.learning is not None and (why := unlearnable(self.strategy)) is not None:
            raise ValueError(f"learning: {why}")


class DecisionInputs(msgspec.Struct):
    tick: int
    pose: Pose
    percepts: Percepts | None = None
    imu: Imu | None = None
    referee: Referee | None = None
    team: list[TeamState] = []


class SharingDecisionInputs(DecisionInputs):
    shared: list[CaseShare] = []  # teammates' learning (learning.share)


class DecisionOutputs(msgspec.Struct):
    intent: Intent
    share: CaseShare | None = None
    retrieval: Retrieved | None = None  # the intent's retrieval, on the ticks that make one


def make_role(ctx: RoleContext) -> Role:
    """Decision under the node shell: steps on each pose, with that tick's percepts, IMU and
    referee, and the teammates' team-channel states; a new trial starts afresh.

    In lockstep the states of the previous tick of the teammates in ``team_robots`` are a
    synchronised input (so every run sees the same ones); in realtime, or with no teammates, they
    are whatever arrived since the last step.
    """
    wiring = params_of("decision", ctx.params, DecisionRoleParams)
    decision = Decision(ctx.team, ctx.robot, wiring.strategy, params_of("decision", ctx.params, DecisionParams),
                        wiring.learning, wiring.team_robots)

    def mine(role: str, topic: str) -> str:
        return keys.data_key(ctx.team, ctx.robot, role, topic)

    mates = tuple(keys.data_key(ctx.team, r, "communication", "team") for r in wiring.team_robots if r != ctx.robot)
    team_key = keys.data_pattern(ctx.team, keys.ANY, "communication", "team")
    team = Input(team_key, TeamState, kind="sync", publishers=mates, lag=1, deadline_s=wiring.team_deadline_s) \
        if wiring.mode == "lockstep" and mates else Input(team_key, TeamState, kind="fifo")

    def step(inputs: DecisionInputs) -> DecisionOutputs:
        chosen = decision.step(inputs.tick, inputs.percepts, inputs.pose, inputs.team, inputs.referee, inputs.imu,
                               getattr(inputs, "shared", ()))
        # Nothing is sent on a trial's last tick: the next trial starts without what came before.
        ending = inputs.referee is not None and inputs.referee.state == "finished"
        share = None if decision.learner is None or ending else decision.learner.take_share()
        retrieved = None if chosen.retrieval is None else Retrieved(
            record=chosen.retrieval, trial=0 if inputs.referee is None else inputs.referee.trial)
        return DecisionOutputs(chosen, share, retrieved)

    inputs = {"pose": Input(mine("localization", "pose"), Pose),
              "percepts": same_tick(mine("vision", "percepts"), Percepts),
              "imu": same_tick(keys.sim_key(ctx.team, ctx.robot, "imu"), Imu),
              "referee": same_tick(keys.SIM_REFEREE, Referee), "team": team}
    outputs = {"intent": Output(mine("decision", "intent"), Intent),
               "retrieval": Output(mine("decision", "retrieval"), Retrieved)}
    reads = _wire_sharing(ctx, wiring.learning, inputs, outputs)
    return Role(name="decision", step=step, reads=reads, reset=decision.reset,
                inputs=inputs, outputs=outputs, trigger=OnTick("pose"))


def _wire_sharing(ctx: RoleContext, learning: LearningParams | None, inputs: dict, outputs: dict) -> type:
    """With ``learning.share``, the teammates' learning as it arrives and this robot's to send;
    the inputs Struct the step reads."""
    if learning is None or learning.share is None:
        return DecisionInputs
    inputs["shared"] = Input(keys.data_pattern(ctx.team, keys.ANY, "decision", "learned"), CaseShare, kind="fifo")
    outputs["share"] = Output(keys.data_key(ctx.team, ctx.robot, "decision", "learned"), CaseShare)
    return SharingDecisionInputs


def cli(argv: list[str] | None = None) -> int:
    """The decision process; ``--strategy NAME`` is short for ``--param strategy=NAME``."""
    args = list(sys.argv[1:] if argv is None else argv)
    for i, arg in enumerate(args):
        if arg == "--strategy" and i + 1 < len(args):
            args[i:i + 2] = ["--param", f"strategy={args[i + 1]}"]
            break
        if arg.startswith("--strategy="):
            args[i] = "--param"
            args.insert(i + 1, f"strategy={arg.split('=', 1)[1]}")
            break
    return main(make_role, args)


if __name__ == "__main__":
    raise SystemExit(cli())
