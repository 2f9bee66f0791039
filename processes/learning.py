"""Learning in play: the decision role's revise and retain, and the robot's own case base on disk.

Off unless the decision parameters name ``learning`` (docs/learning-in-play.md). When on, the
robot's case-based strategy (``qcbr``, ``qcbr-paper`` or ``metric``) plays from the robot's own
``qcbr-casebase/2`` file, ``<folder>/<team>-<robot>.json``; a missing file starts from the
strategy's shipped base, every case authored. After each decision the
:class:`~processes.strategies.play_judge.PlayJudge` names the plays that ended, and the
:class:`Learner`

- **revises**: credits an adopted case with its outcome (:func:`qcbr.learned.credit`), and, when
  the reactive play competes (``policy.reactive_competes``), the reactive play's own record with
  the outcome of each of its plays;
- **retains**: a reactive play, or a seeded variation of it (:mod:`exploration`), that scored
  becomes a case (:mod:`retained_case`), merged into a near-duplicate or added
  (:func:`qcbr.learned.retain`), and credited with its goal; an added case brings its mirror
  image (``~mirror``, uncredited), as every authored case does;
- then maintains the base (:func:`qcbr.learned.maintain`), saves it atomically, and gives the
  strategy the usable cases (:func:`qcbr.learned.usable`) to retrieve from, and, with
  ``rank_by_worth``, what they are worth (:func:`qcbr.learned.preference`).

So a decision process killed at any moment restarts from the last change saved: no retained case
is lost, and the file is whole.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Optional, TypeVar

import msgspec

from cross.config import ConfigError
from processes.case_sharing import CaseShare, Outbox, ShareParams, refusal, retained_prefix
from processes.strategies.exploration import EXPLORE_PREFIX, Explorer, ExploreParams
from processes.strategies.play_judge import JudgeParams, PlayJudge, Verdict
from processes.strategies.retained_case import retained_case
from processes.strategies.scene_context import scene_context
from qcbr.casebase_io import load_learned, save_learned
from qcbr.cases import CaseBase
from qcbr.errors import QcbrError
from qcbr.learned import (LearnedCaseBase, LearningPolicy, credit, keeping_reactive, learned, maintain, preference,
                          retain, usable)
from qcbr.mirror import mirror_case
from qcbr.retrieval import REACTIVE_ID

T = TypeVar("T")
_log = logging.getLogger("processes.learning")
Folder = Annotated[str, msgspec.Meta(min_length=1, max_length=4096)]


class LearningParams(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """``learning = {folder = "...", policy = {...}, judge = {...}, share = {...}}`` in a robot's
    parameters: ``policy`` is a :class:`qcbr.learned.LearningPolicy`, ``judge`` a
    :class:`JudgeParams`, ``share`` a :class:`~processes.case_sharing.ShareParams` (absent: no
    sharing), each checked here so that a bad value is named with its field."""

    folder: Folder  # the robot's case base is <folder>/<team>-<robot>.json
    policy: dict[str, Any] = {}
    judge: dict[str, Any] = {}
    share: Optional[dict[str, Any]] = None  # absent: learn alone (processes/case_sharing.py)
    explore: dict[str, Any] = {}  # processes/strategies/exploration.py; rate 0: no exploration
    # Play from the file's cases and utilities, and change nothing (no credit, retain, save or
    # share): how a snapshot is evaluated on held-out seeds (experiment/learn.py).
    frozen: bool = False

    def __post_init__(self) -> None:
        if "\0" in self.folder:
            raise ValueError("folder: a path cannot hold a NUL character")
        place = Path(self.folder)
        existing = next((p for p in (place, *place.parents) if p.exists()), Path("."))
        if not existing.is_dir() or not os.access(existing, os.W_OK | os.X_OK):
            raise ValueError(f"folder {self.folder!r}: {existing} is not a folder this process can write in")
        self.learning_policy(), self.judge_params(), self.share_params(), self.explore_params()

    def learning_policy(self) -> LearningPolicy:
        return _convert(self.policy, LearningPolicy, "policy")

    def judge_params(self) -> JudgeParams:
        return _convert(self.judge, JudgeParams, "judge")

    def explore_params(self) -> ExploreParams:
        return _convert(self.explore, ExploreParams, "explore")

    def share_params(self) -> ShareParams | None:
        return None if self.share is None else _convert(self.share, ShareParams, "share")


def _convert(table: dict[str, Any], kind: type[T], name: str) -> T:
    """``table`` as ``kind``; a bad field raises ValueError naming ``name.field`` and its value."""
    try:
        return msgspec.convert(table, kind)
    except (msgspec.ValidationError, QcbrError) as exc:
        message, _, where = str(exc).partition(" - at `$")
        key = where.rstrip("`").lstrip(".")
        if key in table:
            raise ValueError(f"{name}.{key} {table[key]!r}: {message}") from None
        raise ValueError(f"{name}: {message}") from None


def casebase_path(folder: str, team: str, robot: int) -> Path:
    """Where the case base of robot ``robot`` of ``team`` is kept."""
    return Path(folder) / f"{team}-{robot}.json"


@dataclass
class Counts:
    """What the learner did since it started (a process's share of the robot's history)."""

    credited: int = 0
    retained: int = 0
    merged: int = 0
    forgotten: int = 0
    saves: int = 0
    received: int = 0  # cases teammates shared
    refused: int = 0  # shares that failed their checks


class Learner:
    """One robot's learning: its case base, its judge, and the strategy it teaches."""

    def __init__(self, strategy, team: str, robot: int, params: LearningParams, team_robots=()) -> None:
        self.strategy, self.team, self.robot = strategy, team, robot
        self.team_robots = list(team_robots)
        self.frozen = params.frozen
        share = None if params.frozen else params.share_params()
        self.outbox = None if share is None else Outbox(team, robot, share, strategy.p.period_s)
        self.policy = params.learning_policy()
        self.path = casebase_path(params.folder, team, robot)
        self.frame = getattr(strategy.p, "frame", "field")  # the labels of the strategy's base
        self.judge = PlayJudge(robot, strategy.p.commit_max_s, strategy.p.period_s, params.judge_params())
        self.counts = Counts()
        explore = params.explore_params()
        if not self.frozen and explore.rate > 0.0:
            strategy.explorer = Explorer(explore, team, robot)
        if not self.frozen:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self.base = load_learned(str(self.path)) if self.path.exists() else learned(strategy.retriever.casebase)
        except QcbrError as exc:
            raise ConfigError(f"learning: {exc}") from None
        if self.policy.reactive_competes:
            self.base = keeping_reactive(self.base)
        self._taught: CaseBase = strategy.retriever.casebase  # a missing file: the very retriever it has
        self._teach()

    def reset(self, referee=None) -> None:
        """A new trial (announced by ``referee``): the plays under way are dropped unjudged, and
        exploration draws afresh from the trial's seed."""
        self.judge.reset()
        if self.strategy.explorer is not None and referee is not None:
            self.strategy.explorer.reset(referee.seed, referee.trial)

    def observe(self, s, chosen, referee) -> list[Verdict]:
        """Judge the decision just made, learn from the plays that ended; those plays."""
        if self.frozen:
            return []
        verdicts = self.judge.observe(s, self.strategy.play, chosen, referee)
        if verdicts:
            self.learn(verdicts)
        return verdicts

    def learn(self, verdicts: Iterable[Verdict]) -> None:
        """Revise and retain from ``verdicts``, then maintain, save and teach the strategy."""
        base = self.base
        for v in verdicts:
            if v.case.startswith(EXPLORE_PREFIX):
                if v.outcome == "goal":
                    base = self._retain(base, v)
                continue
            if not v.fallback or base.reactive is not None:
                before, context = base.step, self._context(v)
                base = credit(base, v.case, v.outcome, context)
                self.counts.credited += base.step > before
                if base.step > before and self.outbox is not None:
                    self.outbox.tell_credit(v.case, v.outcome, context)
            if v.fallback and v.outcome == "goal":
                base = self._retain(base, v)
        self._keep(base)

    def receive(self, shares: Iterable[CaseShare]) -> None:
        """Learn what teammates shared: their retained cases, then their credits of cases this
        robot holds; a share that fails its checks is refused whole (and counted)."""
        if self.frozen:
            return
        base = self.base
        for share in shares:
            if share.robot == self.robot and share.team == self.team:
                continue  # this robot's own, heard back
            why = refusal(share, self.team, self.robot, self.team_robots)
            if why:
                self.counts.refused += 1
                _log.warning("refused a case share from %s/%d: %s", share.team, share.robot, why)
                continue
            for case in share.cases:
                if case.id not in base.records:
                    base, _ = retain(base, case, self.policy)
                    self.counts.received += 1
            held = {c.id for c in base.cases.cases}
            if base.reactive is not None:
                held.add(REACTIVE_ID)  # teammates' plays of the reactive fallback count too
            in_context = self.policy.context == "scene"
            for note in share.credits:
                if note.case in held:
                    base = credit(base, note.case, note.outcome, note.context if in_context else None)
        self._keep(base)

    def take_share(self) -> CaseShare | None:
        """The message to send teammates this step, if sharing and there is news within budget."""
        return None if self.outbox is None else self.outbox.take()

    def _keep(self, base: LearnedCaseBase) -> None:
        if base is self.base:
            return
        kept = maintain(base, self.policy)
        self.counts.forgotten += len(base.cases) - len(kept.cases)
        self.base = kept
        save_learned(kept, str(self.path))
        self.counts.saves += 1
        self._teach()
        _log.info("%s: step %d, %d cases (%s)", self.path, kept.step, len(kept.cases), self.counts)

    def _retain(self, base: LearnedCaseBase, v: Verdict) -> LearnedCaseBase:
        case_id = f"{retained_prefix(self.team, self.robot)}{base.step}"
        if v.case.startswith(EXPLORE_PREFIX):  # the variation as the strategy made and played it
            played = self.strategy.explorer.cases.get(v.case)
            case = None if played is None else msgspec.structs.replace(played, id=case_id)
        else:
            case = retained_case(case_id, v.scene, v.record, self.frame)
        if case is None:
            return base
        size = len(base.cases)
        base, kept = retain(base, case, self.policy)
        if len(base.cases) > size:
            added = base.cases.cases[-1]
            base, _ = retain(base, mirror_case(added), self.policy)  # the same play on the other side
            self.counts.retained += 1
            if self.outbox is not None:
                for new in base.cases.cases[size:]:
                    self.outbox.tell_case(new)
        else:
            self.counts.merged += 1
        context = self._context(v)
        if self.outbox is not None:
            self.outbox.tell_credit(kept, "goal", context)
        return credit(base, kept, "goal", context)

    def _context(self, v: Verdict) -> str | None:
        """The scene context a play is credited in (``policy.context``), or None."""
        return scene_context(v.scene) if self.policy.context == "scene" else None

    def _teach(self) -> None:
        """Give the strategy the usable cases and what they are worth; the same cases in the same
        order as last time (most credits leave the order as it was) need no new retriever, whose
        packing costs tens of milliseconds in a base of thousands."""
        cases = usable(self.base, self.policy)
        taught = self._taught.cases
        if cases is not self._taught and not (len(cases.cases) == len(taught)
                                              and all(a is b for a, b in zip(cases.cases, taught))):
            self.strategy.use_casebase(cases)
            self._taught = cases
        self.strategy.retriever.prefer = preference(self.base, self.policy)
