"""The bus takes a key's samples from other sessions in once for all the process's subscribers of
that key: one decode, the same message handed to each, and a refused payload counted by each."""

from __future__ import annotations

import time

from cross.bus import Bus
from cross.codec import Decoder, encode, encoding_of
from cross.config import SessionConfig
from cross.messages import Pose
from cross.session import open_session
from cross_harness import wait_for

KEY = "cross/blue/1/localization/pose"


def test_two_subscribers_of_one_key_get_one_decoded_message_and_each_count_a_refusal(hub):
    endpoint, session = hub
    first: list[Pose] = []
    second: list[Pose] = []
    first_decoder, second_decoder = Decoder(), Decoder()
    with open_session(SessionConfig(mode="peer", listen=[], connect=[endpoint])) as own:
        bus = Bus(own)
        bus.subscribe(KEY, Pose, lambda key, msg, now: first.append(msg), first_decoder)
        bus.subscribe(KEY, Pose, lambda key, msg, now: second.append(msg), second_decoder)
        publisher = session.declare_publisher(KEY, encoding=encoding_of(Pose))
        assert wait_for(lambda: publisher.matching_status.matching, 5), "the bus's subscriber never matched"

        def heard(tick: int) -> bool:
            publisher.put(encode(Pose(tick=tick, x_m=1.0, y_m=0.0, theta_rad=0.0)))
            deadline = time.monotonic() + 2.0
            while time.monotonic() < deadline and not (first and first[-1].tick == tick):
                bus.wait(time.monotonic() + 0.1)
            return bool(first) and first[-1].tick == tick

        assert heard(1)
        assert len(first) == len(second) == 1 and first[0] is second[0]  # decoded once, for both
        publisher.put(b"not a pose")
        assert heard(2)  # positive control: what was sent after the garbage arrived, so it was read
        assert [m.tick for m in second] == [1, 2]
        assert first_decoder.total_errors == second_decoder.total_errors == 1
        publisher.undeclare()
