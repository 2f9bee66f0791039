"""The node's input buffers against a plain model of what each promises (hypothesis)."""

from __future__ import annotations

from unittest.mock import patch

from hypothesis import given, settings
from hypothesis import strategies as st

from cross import channels
from cross.channels import HISTORY_TICKS, Fifo, LatestValue, Synchronised
from cross.messages import Pose

PUBLISHERS = ("a", "b")


def _msg(tick: int, n: int) -> Pose:
    return Pose(tick=tick, x_m=float(n), y_m=0.0, theta_rad=0.0)


class _Model:
    """Per publisher, the (tick, message) pairs in push order: a tick lower than the last pushed
    starts over, a tick pushed again moves to the end, only the last HISTORY_TICKS are kept."""

    def __init__(self, lag: int, kept: int) -> None:
        self.lag, self.kept = lag, kept
        self.pushed = {key: [] for key in PUBLISHERS}
        self.newest = {}

    def push(self, key, msg):
        if key not in self.pushed:
            return
        kept = self.pushed[key]
        if kept and msg.tick < kept[-1][0]:
            kept.clear()
        kept[:] = [(t, m) for t, m in kept if t != msg.tick] + [(msg.tick, msg)]
        del kept[:-self.kept]
        self.newest[key] = msg

    def ready(self, tick):
        wanted = tick - self.lag
        return wanted < 0 or all(any(wanted <= t <= tick + 1 for t, _ in kept) for kept in self.pushed.values())

    def value(self, tick):
        if tick < 0:
            return dict(self.newest)
        return {key: m for key, kept in self.pushed.items() for t, m in kept if t == tick - self.lag}

    def missing(self, tick):
        wanted = tick - self.lag
        return [key for key, kept in self.pushed.items() if wanted >= 0 and all(t != wanted for t, _ in kept)]


# Ticks mostly climb, sometimes repeat or skip, now and then fall back (a new trial).
steps = st.lists(st.tuples(st.sampled_from(PUBLISHERS + ("stranger",)), st.sampled_from([1] * 8 + [0, 2, -1, -30])),
                 max_size=120)


@settings(max_examples=300, deadline=None)
@given(steps=steps, lag=st.integers(0, 2), kept=st.sampled_from([2, 3, HISTORY_TICKS]),
       probes=st.lists(st.integers(0, 40), min_size=1, max_size=6))
def test_a_synchronised_input_keeps_per_publisher_histories_as_the_model_does(steps, lag, kept, probes):
    with patch.object(channels, "HISTORY_TICKS", kept):
        channel, model = Synchronised(PUBLISHERS, lag), _Model(lag, kept)
        ticks = dict.fromkeys(PUBLISHERS + ("stranger",), 0)
        for n, (key, delta) in enumerate(steps):
            ticks[key] = max(0, ticks[key] + delta)
            channel.push(key, _msg(ticks[key], n))
            model.push(key, _msg(ticks[key], n))
            for tick in (-1, *probes, ticks[key], ticks[key] + lag):
                assert channel.ready(tick) == model.ready(tick)
                assert channel.value(tick) == model.value(tick)
                assert channel.missing(tick) == model.missing(tick)
                # what the shell hands a step: every arrived message in publisher order, or the first
                assert channel.arrived(tick) == list(model.value(tick).values())
                assert channel.first(tick) == next(iter(model.value(tick).values()), None)


def test_a_synchronised_input_waits_for_the_lagged_tick_of_every_publisher():
    channel = Synchronised(PUBLISHERS, lag=1)
    assert channel.ready(0)  # tick -1 is before the first: nothing to wait for
    channel.push("a", _msg(4, 0))
    assert not channel.ready(5) and channel.missing(5) == ["b"]
    channel.push("b", _msg(6, 1))  # b skipped tick 4: a later tick of the same epoch will do
    assert channel.ready(5) and channel.value(5) == {"a": _msg(4, 0)}


def test_latest_keeps_the_newest_and_fifo_keeps_the_last_capacity_in_order():
    latest, fifo = LatestValue(), Fifo(3)
    assert latest.value is None
    for n in range(5):
        latest.push("k", _msg(n, n))
        fifo.push("k", _msg(n, n))
    assert latest.value == _msg(4, 4)
    assert fifo.drain() == [_msg(n, n) for n in (2, 3, 4)] and fifo.drain() == []
