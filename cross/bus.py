"""The local bus: delivery between the parts of one process, and to and from zenoh.

Every part of a process (the roles of a node loop, the simulator's bridge) publishes and
subscribes through one :class:`Bus`. A message for a subscriber in the same process is handed
over as the Struct itself: no encoding, no decoding. It is encoded and put on zenoh only while a
subscriber of another session matches (zenoh's matching status), so observers such as
``cross echo`` and the experiment's ledger still see everything they subscribe to, and a process
nobody listens to spends nothing on the wire. Samples from other sessions are decoded on the
process's own thread (zenoh's callbacks only queue them) and handed over the same way: one
zenoh subscriber per key expression, however many parts of the process subscribe to it, so a
sample crosses into the process, and is decoded, once.

Without a session the bus is purely in-process: the tests' chain of every robot's roles runs
the same wiring and the same scheduling with no zenoh at all.

What is handed over is the publisher's object: messages are values, and nobody changes one after
publishing it. What comes from another session is checked by the decoder (shape and bounds);
what a part of this process publishes is this process's own code, trusted as such.
"""

from __future__ import annotations

import logging
import queue
import time
from collections.abc import Callable
from typing import Literal

import zenoh

from cross import keys
from cross.codec import Decoder, encode, encoding_of
from cross.messages import Message

WAKE = object()  # put in the inbox to end a wait (a stop was requested); carries nothing
Deliver = Callable[[str, Message, float], None]
"""What a subscriber is handed: ``(key, message, now)``, on the process's own thread."""


class Subscription:
    """One subscriber of the process: its key expression, its message type, where it goes."""

    __slots__ = ("key", "type", "deliver", "decoder", "_expr")

    def __init__(self, key: str, kind: type[Message], deliver: Deliver, decoder: Decoder) -> None:
        self.key, self.type, self.deliver, self.decoder = key, kind, deliver, decoder
        self._expr = zenoh.KeyExpr(key)

    def matches(self, key: str) -> bool:
        return self._expr.intersects(zenoh.KeyExpr(key))


class Publisher:
    """One key's publisher: hands each message to the process's matching subscribers, and to
    zenoh while another session's subscriber matches."""

    def __init__(self, bus: Bus, key: str, kind: type[Message], lossless: bool, express: bool) -> None:
        self.key, self.bus = key, bus
        self.local: list[Subscription] = []
        self._zenoh = None
        self.remote = False
        if bus.session is not None:
            # Lockstep must lose nothing (a dropped output stalls the chain until a deadline and
            # makes the run depend on timing), so a lossless publisher blocks under congestion;
            # realtime prefers the newest value and lets zenoh drop.
            congestion = zenoh.CongestionControl.BLOCK if lossless else zenoh.CongestionControl.DROP
            self._zenoh = bus.session.declare_publisher(
                key, encoding=encoding_of(kind), express=express, congestion_control=congestion,
                allowed_destination=zenoh.Locality.REMOTE)
            self._listener = self._zenoh.declare_matching_listener(self._on_matching)
            self.remote = self._zenoh.matching_status.matching

    def _on_matching(self, status: zenoh.MatchingStatus) -> None:
        self.remote = status.matching  # zenoh's thread: a flag, nothing more

    def put(self, message: Message) -> None:
        inbox = self.bus.inbox
        for subscription in self.local:
            inbox.put((subscription, self.key, message))
        if self.remote:
            self._zenoh.put(encode(message))
        if (tap := self.bus.tap) is not None:
            tap(self.key, message)


class Bus:
    """Every publisher and subscriber of one process, on one session (or none)."""

    def __init__(self, session: zenoh.Session | None, mode: Literal["lockstep", "realtime"] = "lockstep",
                 express: bool = True) -> None:
        self.session, self.mode = session, mode
        self.express = express
        """Whether publishers send each message at once by default (zenoh's ``express``), or let
        zenoh batch what a tick puts: a process that hosts every role of a launch sends only
        observers' copies, off the lockstep path, and batching them costs fewer writes and
        wake-ups in every process they pass through."""
        self.inbox: queue.SimpleQueue = queue.SimpleQueue()
        self._subscriptions: list[Subscription] = []
        self._publishers: list[Publisher] = []
        self._zenoh_subscribers: list = []
        self._remote: dict[str, list[Subscription]] = {}  # key expression -> its subscriptions, in order
        self.tap: Callable[[str, Message], None] | None = None
        """Called with ``(key, message)`` of every message this process's own publishers put, on
        the publishing thread, when set: a read-only look at the process's traffic (the view
        stream's, :mod:`cross.view.stream`), which delivers nothing and never changes the run."""

    def subscribe(self, key: str, kind: type[Message], deliver: Deliver, decoder: Decoder) -> None:
        """Hand ``deliver`` every message on ``key`` (a key expression) of type ``kind``, from
        this process or another; ``decoder`` checks (and counts) what comes from another."""
        subscription = Subscription(key, kind, deliver, decoder)
        self._subscriptions.append(subscription)
        for publisher in self._publishers:
            if subscription.matches(publisher.key):
                publisher.local.append(subscription)
        if self.session is None:
            return
        sharing = self._remote.get(key)
        if sharing is not None:
            sharing.append(subscription)
            return
        sharing = self._remote[key] = [subscription]
        inbox = self.inbox

        def on_sample(sample: zenoh.Sample) -> None:
            inbox.put((sharing, None, sample))

        self._zenoh_subscribers.append(
            self.session.declare_subscriber(key, on_sample, allowed_origin=zenoh.Locality.REMOTE))

    def publisher(self, key: str, kind: type[Message], lossless: bool | None = None,
                  express: bool | None = None) -> Publisher:
        """A publisher on the concrete ``key``; ``lossless`` defaults to the run mode's choice
        (lockstep: block under congestion; realtime: drop), ``express`` to the bus's."""
        lossless = self.mode == "lockstep" if lossless is None else lossless
        express = self.express if express is None else express
        publisher = Publisher(self, key, kind, lossless, express)
        publisher.local = [s for s in self._subscriptions if s.matches(key)]
        self._publishers.append(publisher)
        return publisher

    def joined(self) -> Callable[[], bool]:
        """A check of whether another role declared its liveliness token since the check before: a
        role declares it once it listens (:mod:`cross.node`), so one that just started, or came
        back from a partition, has missed what was published before. Cheap enough for every turn
        of a loop (a count that zenoh's thread raises, read on the caller's); always False
        without a session."""
        if self.session is None:
            return lambda: False
        tokens, checked = [0], [0]  # raised by zenoh's thread only, and read by the caller only

        def on_token(sample: zenoh.Sample) -> None:
            if sample.kind == zenoh.SampleKind.PUT:
                tokens[0] += 1

        self._zenoh_subscribers.append(self.session.liveliness().declare_subscriber(keys.ROLE_LIVELINESS, on_token))

        def check() -> bool:
            if tokens[0] == checked[0]:
                return False
            checked[0] = tokens[0]
            return True

        return check

    def wake(self) -> None:
        """End the current wait now (reentrant: a signal handler may call it)."""
        self.inbox.put(WAKE)

    def wait(self, until: float) -> bool:
        """Wait for the inbox until the monotonic time ``until`` at most, then hand over
        everything waiting; whether anything came (a wake counts)."""
        try:
            item = self.inbox.get(timeout=max(0.0, until - time.monotonic()))
        except queue.Empty:
            return False
        now = time.monotonic()
        get = self.inbox.get_nowait
        while True:
            if item is not WAKE:
                subscription, key, message = item
                if key is None:  # a zenoh sample from another session, for every subscription of its key
                    _deliver_sample(subscription, message, now)
                else:
                    subscription.deliver(key, message, now)
            try:
                item = get()
            except queue.Empty:
                return True


def _deliver_sample(subscriptions: list[Subscription], sample: zenoh.Sample, now: float) -> None:
    """Decode ``sample`` once per message type and hand it to each of ``subscriptions`` in turn;
    a payload one decoder refuses is refused by each subscription's own decoder, so each counts it."""
    key, payload, encoding = str(sample.key_expr), sample.payload.to_bytes(), str(sample.encoding)
    decoded: dict[type, Message | None] = {}
    for subscription in subscriptions:
        kind = subscription.type
        message = decoded.get(kind, payload)
        if message is payload or message is None:
            message = decoded[kind] = subscription.decoder.decode(key, payload, kind, encoding)
        if message is not None:
            subscription.deliver(key, message, now)


def decoder_for(name: str) -> Decoder:
    """A decoder that logs under ``cross.node.<name>``."""
    return Decoder(logging.getLogger(f"cross.node.{name}"))
