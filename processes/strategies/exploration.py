"""Exploration (docs/learning-in-play.md, "Exploration"): a seeded variation of the reactive play,
so that a robot can learn plays its case base does not hold, even from an empty one.

With ``learning.explore.rate`` above 0, whenever the coordinator would play a play that passes
to no one (the reactive play, when no case applies, or a case of it: a retained reactive play, a
shot), it instead plays, with that probability, a *variation*: a pass to a teammate, who runs to
a point ahead of the ball and shoots. A retained reactive play would otherwise stop the
exploring: a qualitative method retrieves it almost everywhere. The point is drawn ``ahead_m``
beyond the ball towards the opponent goal and up to ``across_m`` to either side, inside the
field. The variation is written as an authored situation is (:class:`playbook.Situation`, blue
attacking +x), made into a case of the strategy's own form, and played through the strategy's
own retrieval and reuse, so the metric method plays it only if its conditions hold (the pass's
path clear of opponents) and each method places the run as it places an authored one. A
variation that scores is retained like a reactive play that scores (processes/learning.py).

Every draw comes from a generator seeded by the referee's seed and trial, the team and the robot,
so a seeded trial explores the same way every time it is played, also after a restart.
"""

from __future__ import annotations

import math
import zlib
from typing import Annotated

import msgspec
import numpy as np

from processes.field import HALF_LENGTH_M, HALF_WIDTH_M
from processes.strategies.playbook import Situation as Play
from processes.strategies.retained_case import authored_scene
from processes.strategies.situation import Situation
from qcbr.cases import Kick, Pass

#: Case ids of variations begin so; a retained one is renamed like every retained case.
EXPLORE_PREFIX = "explore-"
#: How far inside the lines a run target is kept.
MARGIN_M = 0.3
Metres = Annotated[float, msgspec.Meta(ge=0.0, le=6.0)]


class ExploreParams(msgspec.Struct, kw_only=True, frozen=True, forbid_unknown_fields=True):
    """``learning.explore``: how often the reactive play is varied, and where the run goes."""

    rate: Annotated[float, msgspec.Meta(ge=0.0, le=1.0)] = 0.0
    ahead_m: tuple[Metres, Metres] = (0.5, 2.5)
    across_m: Metres = 1.5

    def __post_init__(self) -> None:
        if self.ahead_m[0] > self.ahead_m[1]:
            raise ValueError(f"ahead_m {list(self.ahead_m)!r}: the first bound must not exceed the second")


class Explorer:
    """One robot's seeded variations; :meth:`reset` at every trial, :meth:`vary` at a reactive play."""

    def __init__(self, params: ExploreParams, team: str, robot: int) -> None:
        self.p, self.team, self.robot = params, team, robot
        self.cases: dict = {}  # the variations played this trial, by case id, as the strategy made them
        self.reset(0, 0)

    def reset(self, seed: int, trial: int) -> None:
        """A new trial: draws start afresh from (seed, trial, team, robot)."""
        self.rng = np.random.default_rng([seed, trial, zlib.crc32(self.team.encode()), self.robot])
        self.count = 0
        self.cases.clear()

    def vary(self, s: Situation) -> Play | None:
        """A variation of the reactive play in scene ``s`` (see the module docstring), or None: not
        drawn this time, or no pose, ball or teammate to pass to. One draw decides, two more
        places the run (so the draws follow the decisions only)."""
        at = authored_scene(s)
        if self.p.rate <= 0.0 or at is None or not at.teammates:
            return None
        if self.rng.random() >= self.p.rate:
            return None
        bx, by = at.ball
        ahead, across = self.rng.uniform(*self.p.ahead_m), self.rng.uniform(-self.p.across_m, self.p.across_m)
        target = (min(bx + ahead, HALF_LENGTH_M - MARGIN_M),
                  max(-HALF_WIDTH_M + MARGIN_M, min(HALF_WIDTH_M - MARGIN_M, by + across)))
        placed = list(at.teammates)
        receiver = min(range(len(placed)), key=lambda i: math.dist(placed[i], target))
        placed.insert(0, placed.pop(receiver))  # the receiver is teammate1
        self.count += 1
        return Play(
            id=f"{EXPLORE_PREFIX}{self.count}", ball=at.ball, coordinator=at.coordinator, teammates=placed,
            opponents=at.opponents, coordinator_actions=[Pass(to="teammate1")], teammate_targets=[target, *placed[1:]],
            teammate_actions=[[Kick(target="goal")]] + [[] for _ in placed[1:]])
