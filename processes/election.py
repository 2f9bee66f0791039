"""Coordinator election over the team channel: the robot closest to the ball coordinates.

Every robot runs the same rule on the same claims (each robot's ball distance as broadcast, its
own included at the same age as the others'), so all robots reach the same answer without a
handshake. The rule:

- candidates are the robots heard from recently that see the ball and are not fallen;
- the closest candidate wins, ties going to the lower robot number;
- the sitting coordinator keeps the role unless another candidate is closer by more than
  ``hysteresis_m`` — the measured distances are noisy, and a coordinator that changes every tick
  would restart its play every tick;
- with no candidate the sitting coordinator stays if it is still heard from, else the lowest
  number present coordinates (someone must lead the search).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Claim:
    """One robot's bid: how far it sees the ball (inf if it does not)."""

    robot: int
    ball_distance_m: float = math.inf
    fallen: bool = False

    @property
    def candidate(self) -> bool:
        return math.isfinite(self.ball_distance_m) and not self.fallen


class Election:
    """Keeps the sitting coordinator between steps; ``step(claims)`` -> the coordinator's number."""

    def __init__(self, hysteresis_m: float = 0.3) -> None:
        self.hysteresis_m = hysteresis_m
        self.coordinator = -1

    def reset(self) -> None:
        self.coordinator = -1

    def step(self, claims: list[Claim]) -> int:
        """``claims``: every robot heard from recently, this one included."""
        present = {c.robot: c for c in claims}
        candidates = sorted((c for c in claims if c.candidate), key=lambda c: (c.ball_distance_m, c.robot))
        if not candidates:
            if self.coordinator not in present:
                self.coordinator = min(present, default=-1)
            return self.coordinator
        best = candidates[0]
        sitting = present.get(self.coordinator)
        if sitting is None or not sitting.candidate or \
                sitting.ball_distance_m > best.ball_distance_m + self.hysteresis_m:
            self.coordinator = best.robot
        return self.coordinator
