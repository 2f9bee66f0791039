"""Bad payloads for every subscribed key: random bytes, wrong schemas, wrong field types,
NaN/inf fields and a huge payload, each with the zenoh encoding it is sent with. All seeded."""

from __future__ import annotations

import math
import typing
from typing import Any

import msgspec
import numpy as np

from cross.codec import encode, encoding_of
from cross.messages import ENCODING, Heartbeat, Message

HUGE_BYTES = 2_000_000


def _value(annotation: Any, number: float) -> Any:
    """A value of ``annotation`` in which every float is ``number``."""
    if annotation is float:
        return number
    if annotation is int:
        return 0
    if annotation is str:
        return "x"
    if annotation is bool:
        return False
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin is typing.Literal:
        return args[0]
    if origin is list:
        return [_value(args[0], number)]
    if origin is dict:
        return {}
    if args:  # a union such as float | None: its first member
        return _value(args[0], number)
    if isinstance(annotation, type) and issubclass(annotation, msgspec.Struct):
        return filled(annotation, number)
    raise TypeError(f"no sample value for {annotation!r}")


def filled(cls: type[msgspec.Struct], number: float) -> msgspec.Struct:
    """An instance of ``cls`` with every field set and every float equal to ``number``."""
    return cls(**{f.name: _value(f.type, number) for f in msgspec.structs.fields(cls)})


def bad_payloads(cls: type[Message], rng: np.random.Generator, random_count: int = 20) -> list[tuple[str, bytes, str | None]]:
    """(what, payload, encoding or None for zenoh's default) for an input of type ``cls``."""
    own = str(encoding_of(cls))
    payloads: list[tuple[str, bytes, str | None]] = [
        ("random bytes", rng.bytes(int(rng.integers(1, 257))), None) for _ in range(random_count)
    ]
    payloads += [
        ("another schema", encode(Heartbeat(role="x", pid=1)), str(encoding_of(Heartbeat))),
        ("another encoding", b'{"tick": 1}', "application/json"),
        ("wrong field types", msgspec.msgpack.encode({"tick": "soon", "stamp_ns": [1]}), own),
        ("NaN fields", encode(filled(cls, math.nan)), own),
        ("infinite fields", encode(filled(cls, math.inf)), own),
        ("-infinite fields", encode(filled(cls, -math.inf)), ENCODING),
        ("huge", rng.bytes(HUGE_BYTES), own),
    ]
    return payloads
