"""The coordinator and executor behaviour that Q-CBR and the metric method share.

The coordinator retrieves a case (how, is the subclass's :meth:`retrieve`) and plays the ball
action of the case, holding a pass (waiting at the ball) until the receiver is near its point, the
play has lasted ``pass_wait_s`` or an opponent comes within ``pass_pressure_m`` of the ball. A
retrieval without a candidate falls back to the reactive play, teammates told to wait. Executors
follow the coordinator's latest assignment (:func:`team_play.next_action`); robots without one
stand and watch the ball. How long a play lasts is ``commit``'s choice, the same for both methods:

- ``commit = true``: an adopted case is played out, as Ros et al. play theirs: it is abandoned
  only when its conditions fail — the coordinator loses the ball, an opponent takes it (within
  ``taken_m`` and nearer to it than the coordinator), or the play has lasted ``commit_max_s`` —
  and no retrieval is made while it holds. The pass's receiver, once it is nearer to the ball and
  so becomes the coordinator, finishes its own action list of the case (its shot at goal)
  instead of retrieving anew, if the case's assignment reached it within ``inherit_s``.
- ``commit = false``: the coordinator retrieves every ``retrieve_every_s``; a new retrieval
  replaces the play under way only if it names another play and the ball has moved
  (``replan_ball_moved_m``) or the play has lasted ``play_max_s`` (walking to the ball changes
  what the coordinator sees, not the play). A new coordinator retrieves at once.
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import msgspec

from cross.messages import Action, Assignment, Intent, PassAction, RetrievalRecord, WaitAction, WalkToAction
from processes.strategies.playbook import cases_of, play_of
from processes.strategies.reactive import Reactive
from processes.strategies.scene_context import scene_context
from processes.strategies.situation import Situation, intent, search
from processes.strategies.team_play import BALL_ACTIONS, next_action, opponents_seen
from qcbr.cases import CaseBase


class CasePlayParams(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    retrieve_every_s: float = 1.0
    reach_m: float = 0.6  # the ball this close to an executor: it plays its ball action
    pass_ready_m: float = 0.5  # pass once the receiver is this close to its point ...
    pass_wait_s: float = 3.0  # ... or once the play is this old ...
    pass_pressure_m: float = 1.2  # ... or at once when an opponent is this close to the ball
    replan_ball_moved_m: float = 0.5  # a play goes on until the ball has moved this far ...
    play_max_s: float = 8.0  # ... or for this long; a retrieval of another play waits till then
    commit: bool = True  # play an adopted case out (see the module docstring)
    commit_max_s: float = 20.0
    taken_m: float = 0.3
    inherit_s: float = 2.0
    period_s: float = 0.05
    situations: str = ""  # another authored list instead of the shipped one


@dataclass
class Play:
    """The case the coordinator plays since ``tick``: its own actions, the executors' assignments,
    and for each pass's field point the robot receiving it."""

    tick: int
    case: str
    coordinator_actions: list[Action]
    assignments: list[Assignment]
    fallback: bool = False
    receivers: dict[tuple[float, float], int] = field(default_factory=dict)
    ball_field: tuple[float, float] | None = None  # where the ball was when the play began


class CasePlayer(ABC):
    """Base of the case-based strategies; subclasses set ``name`` and implement :meth:`retrieve`."""

    name = "case"

    def __init__(self, params: CasePlayParams) -> None:
        self.p = params
        self.reactive = Reactive()
        self.explorer = None  # a learning robot's Explorer (exploration.py), or none
        self.every_ticks = max(1, round(params.retrieve_every_s / params.period_s))
        self.reset()

    @abstractmethod
    def retrieve(self, s: Situation, ball: tuple[float, float]) -> tuple[Play, RetrievalRecord]:
        """Retrieve and reuse a case for the coordinator's situation ``s`` (ball in its frame)."""

    def _retrieve(self, s: Situation, ball: tuple[float, float]) -> tuple[Play, RetrievalRecord]:
        """:meth:`retrieve`, or, where it gives a play that passes to no one (the reactive play,
        or a case of it such as a retained reactive play) and the explorer draws a variation,
        that variation played as a case (:mod:`exploration`)."""
        play, record = self.retrieve(s, ball)
        passes = any(isinstance(a, PassAction) for a in play.coordinator_actions)
        variation = None if passes or self.explorer is None else self.explorer.vary(s)
        if variation is None:
            return play, record
        case = cases_of(variation, getattr(self.p, "frame", "body"), getattr(self.p, "anchor", "coordinator"))[0]
        kept = self.retriever
        self.use_casebase(CaseBase(cases=(case,)))
        try:
            varied, why = self.retrieve(s, ball)
        finally:
            self.retriever = kept
        if varied.fallback:  # the method's own conditions rule the variation out
            return play, record
        self.explorer.cases[case.id] = case
        why.reason = f"exploring: {why.reason}" if why.reason else "exploring"
        return varied, why

    def context(self, s: Situation) -> str | None:
        """The scene context of ``s`` when the retriever weighs worth in context, else None (then
        it is not computed)."""
        prefer = self.retriever.prefer
        return scene_context(s) if prefer is not None and (prefer.in_context or prefer.local) else None

    @abstractmethod
    def use_casebase(self, base: CaseBase) -> None:
        """Retrieve from ``base`` from now on."""

    def reset(self) -> None:
        self.play: Play | None = None
        self.retrieved_tick = 0
        self.received: tuple[Assignment, int] | None = None  # the last assignment, and when it came

    def decide(self, s: Situation) -> Intent:
        if not s.playing:
            return intent(self.name, WaitAction())
        if s.is_coordinator:
            return self._coordinate(s)
        self.play = None
        if s.assignment is not None and s.assignment.actions:
            self.received = (s.assignment, s.tick)
            chosen = next_action(list(s.assignment.actions), s, self.p.reach_m)
            return Intent(strategy=self.name, action=chosen, case=s.assignment.case)
        return intent(self.name, WaitAction()) if s.ball_robot() is not None else search(self.name, s)

    def _coordinate(self, s: Situation) -> Intent:
        ball = s.ball_robot()
        if ball is None:
            self.play = None
            return search(self.name, s)
        record = None
        if self.p.commit:
            if self.play is None:
                self.play = self._inherited(s)
            held = self.play is not None and not self.play.fallback and self._holds(s)
            # A failed case is replaced at once; the reactive play, every retrieve_every_s.
            due = self.play is None or not self.play.fallback or s.tick - self.retrieved_tick >= self.every_ticks
            if not held and due:
                self.play, record = self._retrieve(s, ball)
                self.retrieved_tick = s.tick
                record.adopted = True
        elif self.play is None or s.tick - self.retrieved_tick >= self.every_ticks:
            found, record = self._retrieve(s, ball)
            self.retrieved_tick = s.tick
            if not (_same_play(self.play, found) or self._play_goes_on(s)):
                found.ball_field = s.ball_field()
                self.play = found
                record.adopted = True
        self.received = None
        play = self.play
        if play.fallback:
            chosen = self.reactive.decide(s).action
        else:
            chosen = next_action(play.coordinator_actions, s, math.inf)  # the coordinator plays the ball
            if isinstance(chosen, PassAction) and not self._receiver_ready(s, play, chosen):
                chosen = WalkToAction(target="ball")  # wait at the ball for the run
        return Intent(strategy=self.name, action=chosen, case=play.case, retrieval=record,
                      assignments=play.assignments)

    def _inherited(self, s: Situation) -> Play | None:
        """The play of a robot that has just become coordinator while executing a case: its own
        actions of that case, played to the end (the receiver of a pass shoots)."""
        if self.received is None or s.tick - self.received[1] > round(self.p.inherit_s / self.p.period_s):
            return None
        assignment = self.received[0]
        if not any(isinstance(a, BALL_ACTIONS) for a in assignment.actions):
            return None
        return Play(s.tick, assignment.case, list(assignment.actions), [])

    def _holds(self, s: Situation) -> bool:
        """Whether a committed play's conditions still hold (the ball is seen: the caller checked)."""
        if s.tick - self.play.tick >= round(self.p.commit_max_s / self.p.period_s):
            return False
        ball = s.ball_robot()
        mine = math.hypot(*ball)
        return not any(math.dist(o, ball) <= self.p.taken_m and math.dist(o, ball) < mine for o in opponents_seen(s))

    def _play_goes_on(self, s: Situation) -> bool:
        """Whether the play under way is still the one to play: the coordinator's own walk to the
        ball changes what it sees, but not the play, until the ball moves or the play grows old."""
        play, ball = self.play, s.ball_field()
        if play is None or play.fallback or play.ball_field is None or ball is None:
            return False
        return (s.tick - play.tick < round(self.p.play_max_s / self.p.period_s)
                and math.dist(ball, play.ball_field) < self.p.replan_ball_moved_m)

    def _receiver_ready(self, s: Situation, play: Play, chosen: PassAction) -> bool:
        if s.tick - play.tick >= round(self.p.pass_wait_s / self.p.period_s):
            return True
        ball = s.ball_robot()
        if any(math.dist(o, ball) <= self.p.pass_pressure_m for o in opponents_seen(s)):
            return True
        point = chosen.target
        robot = play.receivers.get((point.x_m, point.y_m))
        mate = next((m for m in s.teammates if m.robot == robot), None)
        return mate is None or math.hypot(mate.x_m - point.x_m, mate.y_m - point.y_m) <= self.p.pass_ready_m


def _same_play(current: Play | None, found: Play) -> bool:
    """Whether a new retrieval names the play already under way (the same situation, whichever
    opponents it sees): then the play goes on, so runs keep their targets and a pass its clock."""
    return (current is not None and not current.fallback and not found.fallback
            and play_of(current.case) == play_of(found.case))


def fallback_play(s: Situation, case: str, robots: list[int]) -> Play:
    """The reactive play: the coordinator as the reactive agent, the teammates waiting."""
    waits = [Assignment(robot=r, case=case, actions=[WaitAction()]) for r in robots]
    return Play(s.tick, case, [], waits, fallback=True)


def timed(retrieve, query, context: str | None = None) -> tuple[object, float, float]:
    """``(retrieve(query, context), wall µs, this thread's CPU µs)``: how a strategy times its
    retrieval."""
    wall, cpu = time.perf_counter_ns(), time.thread_time_ns()
    found = retrieve(query, context)
    return found, (time.perf_counter_ns() - wall) / 1e3, (time.thread_time_ns() - cpu) / 1e3
