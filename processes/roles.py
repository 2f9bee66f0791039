"""How the pure steps are wired into the ``cross`` node shell: parameters and lockstep inputs.

Every role process gets the compose file's parameters for its robot: the shared ones (``mode``,
``trials``, ``strategy``, ``team_robots`` ...) and its own. A role reads the fields of its
parameter struct and ignores the rest, since the shared table goes to every role; the fields it
reads are validated, and a bad one is a :class:`ConfigError` naming the role and the field.

In lockstep every input a step needs from the same tick is a *synchronised* input (lag 0): the
shell waits until it has arrived, so a step sees exactly the same data in every run and mode.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, TypeVar

import msgspec

from cross.config import ConfigError
from cross.messages import Message
from cross.node import Input

P = TypeVar("P", bound=msgspec.Struct)


def params_of(role: str, params: Mapping[str, Any], kind: type[P]) -> P:
    """The fields of ``kind`` found in ``params``, validated; other keys are someone else's."""
    mine = {k: v for k, v in params.items() if k in kind.__struct_fields__}
    try:
        return msgspec.convert(mine, kind)
    except msgspec.ValidationError as exc:
        raise ConfigError(f"{role} parameters: {exc}") from None


def same_tick(key: str, kind: type[Message], deadline_s: float = 1.0) -> Input:
    """An input whose message of the step's own tick the step waits for."""
    return Input(key, kind, kind="sync", lag=0, deadline_s=deadline_s)


def only(values: Mapping[str, Message] | None) -> Message | None:
    """The one message of a synchronised input with one publisher, or ``None``."""
    return next(iter(values.values()), None) if values else None


class TrialWatch:
    """Tells when a new trial starts: a referee of another (seed, trial), or ticks going back (the
    simulator restarted), so a role can forget what it knew of the previous one."""

    def __init__(self) -> None:
        self.key: tuple[int, int] | None = None
        self.last_tick = -1

    def new_trial(self, tick: int, referee: Any = None) -> bool:
        fresh = False
        if referee is not None:
            key = (referee.seed, referee.trial)
            fresh = self.key is not None and key != self.key
            self.key = key
        if 0 <= tick < self.last_tick:
            fresh = True
        self.last_tick = max(self.last_tick, tick) if not fresh else tick
        return fresh


class OncePerTick:
    """Steps a role at most once per tick: a tick delivered again (the simulator re-publishes its
    first tick until every robot has answered) gets the outputs already computed for it, so the
    roles' state, and their random draws, do not depend on how often start-up repeated it."""

    def __init__(self) -> None:
        self.tick: int | None = None
        self.outputs: Mapping[str, Message] = {}

    def __call__(self, tick: int, compute: Callable[[], Mapping[str, Message]]) -> Mapping[str, Message]:
        if tick < 0 or tick != self.tick:
            self.tick, self.outputs = tick, compute()
        return self.outputs
