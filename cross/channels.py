"""Input buffers of a node: what a role's ``step`` sees of each input.

- :class:`LatestValue` keeps the newest message (sensor streams: a late reader wants now, not then);
- :class:`Fifo` keeps every message until the next step drains them (commands, events);
- :class:`Synchronised` keeps, per expected publisher, the last few messages keyed by tick, so
  the step for tick ``t`` uses exactly the message for tick ``t - lag`` of each publisher, which
  makes lockstep runs identical however the roles are spread over processes.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable

from cross.messages import Message

HISTORY_TICKS = 32
"""Ticks kept per publisher of a synchronised input (a lockstep peer is at most one tick ahead)."""


class LatestValue:
    """The newest message, or None before the first."""

    def __init__(self) -> None:
        self.value: Message | None = None

    def push(self, key: str, msg: Message) -> None:
        self.value = msg


class Fifo:
    """Messages in arrival order, at most ``capacity`` (the oldest are dropped first)."""

    def __init__(self, capacity: int) -> None:
        self._queue: deque[Message] = deque(maxlen=capacity)

    def push(self, key: str, msg: Message) -> None:
        self._queue.append(msg)

    def drain(self) -> list[Message]:
        """Every message since the last drain, oldest first."""
        drained = list(self._queue)
        self._queue.clear()
        return drained


class Synchronised:
    """Per-publisher histories keyed by tick, for the publishers an input expects.

    A message whose tick is lower than the newest of its publisher starts a new epoch (a new
    trial restarts ticks) and drops that publisher's history.
    """

    def __init__(self, publishers: Iterable[str], lag: int) -> None:
        self.lag = lag
        # per publisher, tick -> message in the order pushed (a dict keeps it), oldest first
        self._history: dict[str, dict[int, Message]] = {key: {} for key in publishers}
        self._histories = list(self._history.values())  # the same dicts, in publisher order
        self._newest: dict[str, Message] = {}

    @property
    def publishers(self) -> list[str]:
        return list(self._history)

    def push(self, key: str, msg: Message) -> None:
        history = self._history.get(key)
        if history is None:  # a publisher this input does not wait for
            return
        tick = msg.tick
        # Lower than the last pushed: a new epoch. The same tick again is the last pushed one, so
        # replacing its message keeps the order.
        if history and tick < self._newest[key].tick:
            history.clear()
        history[tick] = msg
        if len(history) > HISTORY_TICKS:
            del history[next(iter(history))]
        self._newest[key] = msg

    def ready(self, tick: int) -> bool:
        """Whether every publisher has delivered what the step for ``tick`` needs.

        A publisher is ready when its history holds a tick in ``[tick - lag, tick + 1]``: exactly
        the wanted one, or a later one of the same epoch (it skipped the wanted tick). A tick before
        the first (``tick - lag < 0``) needs nothing.
        """
        wanted = tick - self.lag
        if wanted < 0:
            return True
        for history in self._histories:
            if wanted in history:  # the usual case: one lookup
                continue
            for t in range(wanted + 1, tick + 2):  # at most lag + 1 more, however long the history
                if t in history:
                    break
            else:
                return False
        return True

    def value(self, tick: int) -> dict[str, Message]:
        """The message of tick ``tick - lag`` of each publisher that has it; for ``tick < 0`` (no
        tick semantics, e.g. realtime), the newest message of each publisher instead."""
        if tick < 0:
            return dict(self._newest)
        wanted = tick - self.lag
        return {key: history[wanted] for key, history in self._history.items() if wanted in history}

    def arrived(self, tick: int) -> list[Message]:
        """``list(value(tick).values())``, without the dict: the messages in publisher order."""
        if tick < 0:
            return list(self._newest.values())
        wanted = tick - self.lag
        return [history[wanted] for history in self._histories if wanted in history]

    def first(self, tick: int) -> Message | None:
        """``next(iter(value(tick).values()), None)``, without the dict: the first publisher's."""
        if tick < 0:
            return next(iter(self._newest.values()), None)
        wanted = tick - self.lag
        for history in self._histories:
            message = history.get(wanted)
            if message is not None:
                return message
        return None

    def missing(self, tick: int) -> list[str]:
        """The publishers without the message the step for ``tick`` needs."""
        wanted = tick - self.lag
        return [key for key, history in self._history.items() if wanted >= 0 and wanted not in history]
