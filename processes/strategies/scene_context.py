"""The kind of scene a play is decided in, for credit in context (docs/learning.md §3).

A case's worth can depend on where on the field it is played: a pass that scores from the
centre circle may lose the ball on a wing. With ``learning.policy.context = "scene"`` a learning
robot credits each play in the context of its scene as well as in all, and weighs a case's worth
in the context of the scene it is deciding in. The context is the same for both case-based
methods, and qualitative: the EOPRA_6 labels, as the coordinator sees them in the direction of
attack (its localization pose, the field's frame turned so that the team attacks +x), of

- the ball,
- the centre of the opponent goal (where on the field the scene is: centre, wing, near the goal),
- each teammate, as a multiset (which of them is which does not matter).

The opponents are left out: they move between decisions, and a context is meant to recur. A scene
without a pose or a ball has no context; its retrieval weighs the cases' overall worth.
"""

from __future__ import annotations

from processes.field import HALF_LENGTH_M, to_field
from processes.strategies.situation import Situation
from qcbr.eopra import EQ, label


def scene_context(s: Situation) -> str | None:
    """The context of the coordinator's scene ``s`` (see the module docstring), or ``None``."""
    ball = s.ball_robot()
    if s.pose is None or ball is None:
        return None
    x, y, turn = s.pose.x_m, s.pose.y_m, s.attack

    def seen(px: float, py: float) -> str:
        name = label((0.0, 0.0, 0.0), (turn * (px - x), turn * (py - y)))
        return "f,vc" if name == EQ else name  # as the qualitative strategies label a point

    pose = (x, y, s.pose.theta_rad)
    mates = sorted(seen(m.x_m, m.y_m) for m in s.teammates if not m.fallen)
    return f"ball {seen(*to_field(pose, *ball))} goal {seen(turn * HALF_LENGTH_M, 0.0)} mates {' '.join(mates)}"
