"""MessagePack on the wire: encode a message, decode a payload without ever raising.

A payload that fails to decode (bad bytes, wrong schema, invalid field) is counted per key,
logged the first time for its key and then at most once per :data:`LOG_EVERY_S` per key, and
dropped: :meth:`Decoder.decode` returns None, and the process lives on.

A message with a NaN in any float field, or an infinity in a field whose default is finite, is
refused the same way: one such value would poison a filter, a pose or a physics body for good.
(A field whose default is infinite, like ``TeamState.ball_distance_m``, uses +inf for
"unknown", so infinities are its values.)
"""

from __future__ import annotations

import functools
import logging
import math
import time
import typing
from typing import TypeVar

import msgspec
import zenoh

from cross.messages import ENCODING, Message, schema_of

M = TypeVar("M", bound=Message)

LOG_EVERY_S = 5.0
_UNSTATED = str(zenoh.Encoding.ZENOH_BYTES)

_encoder = msgspec.msgpack.Encoder()
_log = logging.getLogger("cross.codec")


def encode(msg: Message) -> bytes:
    """The MessagePack bytes of ``msg``."""
    return _encoder.encode(msg)


@functools.cache
def encoding_of(cls: type[Message]) -> zenoh.Encoding:
    """The zenoh encoding of a message type: ``application/msgpack`` with schema ``<Type>/<version>``."""
    return zenoh.Encoding(ENCODING).with_schema(schema_of(cls))


@functools.cache
def _encoding_text(cls: type[Message]) -> str:
    return str(encoding_of(cls))


@functools.cache
def _decoder_for(cls: type[M]) -> msgspec.msgpack.Decoder[M]:
    return msgspec.msgpack.Decoder(cls)


def _may_hold_floats(annotation: object) -> bool:
    if annotation is float or (isinstance(annotation, type) and issubclass(annotation, msgspec.Struct)):
        return True
    return any(_may_hold_floats(arg) for arg in typing.get_args(annotation))


@functools.cache
def _float_fields(cls: type) -> tuple[tuple[str, bool], ...]:
    """The fields of a Struct type that may hold floats, each with whether it may be infinite
    (its default is)."""
    return tuple(
        (f.name, isinstance(f.default, float) and math.isinf(f.default))
        for f in msgspec.structs.fields(cls) if _may_hold_floats(f.type)
    )


def _finite(value: object, may_be_infinite: bool = False) -> bool:
    """Whether every float in ``value`` is a number, and finite unless infinities are allowed."""
    if isinstance(value, float):
        return value == value and (may_be_infinite or value - value == 0.0)  # NaN != NaN; inf - inf is NaN
    if isinstance(value, msgspec.Struct):
        return all(_finite(getattr(value, name), infinite) for name, infinite in _float_fields(type(value)))
    if isinstance(value, (list, tuple)):
        return all(_finite(item) for item in value)
    if isinstance(value, dict):
        return all(_finite(item) for item in value.values())
    return True


def _non_finite_path(value: object, path: str = "$", may_be_infinite: bool = False) -> str:
    """The path of the first float that :func:`_finite` refuses (call it only when it does)."""
    if isinstance(value, msgspec.Struct):
        items = [(f"{path}.{n}", getattr(value, n), infinite) for n, infinite in _float_fields(type(value))]
    elif isinstance(value, (list, tuple)):
        items = [(f"{path}[{i}]", item, False) for i, item in enumerate(value)]
    elif isinstance(value, dict):
        items = [(f"{path}[{k!r}]", item, False) for k, item in value.items()]
    else:
        return path
    for where, item, allowed in items:
        if not _finite(item, allowed):
            return _non_finite_path(item, where, allowed)
    return path


class Decoder:
    """Decodes payloads into messages and keeps the per-key count of failures."""

    def __init__(self, log: logging.Logger = _log) -> None:
        self.errors: dict[str, int] = {}
        self._log = log
        self._last_log: dict[str, float] = {}
        self._unlogged: dict[str, int] = {}

    @property
    def total_errors(self) -> int:
        """Failures over every key."""
        return sum(self.errors.values())

    def decode(self, key: str, payload: bytes, cls: type[M], encoding: str | None = None) -> M | None:
        """The message of type ``cls`` in ``payload`` received on ``key``, or None if it is not one
        (bad bytes, wrong schema or encoding, an invalid field, or a non-finite number).

        ``encoding`` is the zenoh encoding the payload arrived with, as text; when given it must be
        the encoding of ``cls`` (schema included), plain ``application/msgpack``, or zenoh's default
        (no encoding stated), and the bytes must then decode as ``cls``.
        """
        if encoding is not None and encoding not in (ENCODING, _UNSTATED) and encoding != _encoding_text(cls):
            self._fail(key, f"encoding {encoding!r}, expected {_encoding_text(cls)!r}")
            return None
        try:
            msg = _decoder_for(cls).decode(payload)
        except msgspec.DecodeError as exc:  # ValidationError is a DecodeError
            self._fail(key, f"{cls.__name__}: {exc}")
            return None
        if not _finite(msg):
            self._fail(key, f"{cls.__name__}: not a finite number - at `{_non_finite_path(msg)}`")
            return None
        return msg

    def _fail(self, key: str, why: str) -> None:
        self.errors[key] = self.errors.get(key, 0) + 1
        now = time.monotonic()
        last = self._last_log.get(key)
        if last is not None and now - last < LOG_EVERY_S:
            self._unlogged[key] = self._unlogged.get(key, 0) + 1
            return
        self._last_log[key] = now
        suppressed = self._unlogged.pop(key, 0)
        more = f" ({suppressed} more since the last report)" if suppressed else ""
        self._log.warning("dropped a payload on %s: %s%s", key, why, more)
