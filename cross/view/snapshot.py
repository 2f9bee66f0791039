"""The view stream's message: one snapshot of what the page draws, on ``cross/sim/view``.

The simulator's process holds every message of a match (its own truth and referee, and the
roles' poses, percepts and intents, handed over on its bus or heard from the roles' sessions),
so it, not the viewer, samples them: at most 20 snapshots a second of wall time, and only while
someone subscribes (:mod:`cross.view.stream`). A viewer then receives 20 messages a second
instead of every message of a lockstep match, and the launch encodes and sends only those.

The key is under ``cross/sim/`` because the snapshot holds the ground truth: in a secure launch
only ``sim`` may publish there and only the observer receives it (cross/security.py), exactly as
for ``cross/sim/truth``. It has three chunks, so no ``cross/sim/<team>/<robot>/<sensor>`` or
``cross/<team>/<robot>/<role>/<topic>`` pattern matches it.

A snapshot is read from the network by viewers, so every field is bounded: a team is a key
chunk, a robot a number, ages are finite and not negative, and the robots are at most
:data:`MAX_ROBOTS`; the messages inside carry their own bounds.
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from cross import keys
from cross.messages import Intent, Message, Percepts, Pose, Referee, Truth
from cross.numbers import LIMIT

VIEW_KEY = keys.SIM_VIEW
MAX_ROBOTS = 64  # far more than a match has; a bound on what a viewer decodes
MAX_ROBOT_NUMBER = 10_000
MAX_TEAM_LENGTH = 64
Age = Annotated[float, msgspec.Meta(ge=0.0, le=LIMIT)]
Team = Annotated[str, msgspec.Meta(pattern="^[a-z0-9_-]+$", max_length=MAX_TEAM_LENGTH)]
Field = Literal["pose", "percepts", "intent", "retrieved"]


class ViewRobot(msgspec.Struct, kw_only=True):
    """One robot's newest pose, percepts and intent, its last intent that carried a retrieval,
    and how old each was (seconds of wall time) when the snapshot was taken."""

    team: Team
    robot: Annotated[int, msgspec.Meta(ge=0, le=MAX_ROBOT_NUMBER)]
    pose: Pose | None = None
    percepts: Percepts | None = None
    intent: Intent | None = None
    retrieved: Intent | None = None
    age_s: dict[Field, Age] = {}


class ViewState(Message):
    """``cross/sim/view``: a snapshot of the match as the page draws it; ``tick`` is the truth's."""

    truth: Truth | None = None
    referee: Referee | None = None
    robots: Annotated[list[ViewRobot], msgspec.Meta(max_length=MAX_ROBOTS)] = []
