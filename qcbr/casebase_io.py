"""Reading and writing case-base and problem files, with one-line errors a user can act on.

- A case-base file is JSON ``{"format": "qcbr-casebase/1", "cases": [...]}`` (see :mod:`qcbr.cases`).
- A problem file is JSON ``{"problem": {...}}`` with the ``problem`` object of the case format, and
  optionally ``"metric": {...}`` (a :class:`~qcbr.cases.MetricScene`) for the metric baseline.

A decoding error becomes a :class:`QcbrError` naming the file, the case (by id when it has one) and
the field, e.g. ``cb.json: case 'c4' (cases[3]) problem.ball: unknown label 'x,y' (expected ...)``.
Saving writes a temporary file in the same folder, fsyncs it and renames it over the target, so a
reader never sees half a file.
"""

from __future__ import annotations

import os
import re
import tempfile
from typing import Any, Optional, TypeVar

import msgspec

from qcbr.cases import ACTION_NAMES, CaseBase, MetricScene, Problem
from qcbr.eopra import DISTANCES, REGIONS
from qcbr.errors import QcbrError


class ProblemFile(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """The contents of a problem file: the qualitative problem and, optionally, its metric scene."""

    problem: Problem
    metric: Optional[MetricScene] = None


_AT = re.compile(r"^(?P<msg>.*) - at `\$(?P<path>[^`]*)`$", re.S)
_CASE = re.compile(r"^\.cases\[(?P<i>\d+)\]\.?(?P<field>.*)$")
T = TypeVar("T")
_LABEL_HINT = f"REGION,DISTANCE with REGION in {'|'.join(REGIONS)} and DISTANCE in {'|'.join(DISTANCES)}"


def load_casebase(path: str) -> CaseBase:
    """Read and validate a case-base file; any problem raises one QcbrError naming file and field."""
    return _decode(path, CaseBase)


def save_casebase(casebase: CaseBase, path: str) -> None:
    """Write ``casebase`` to ``path`` atomically (temporary file in the same folder, fsync, rename)."""
    folder = os.path.dirname(os.path.abspath(path))
    data = msgspec.json.format(msgspec.json.encode(casebase), indent=1)
    fd, tmp = tempfile.mkstemp(prefix=".casebase-", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as out:
            out.write(data)
            out.write(b"\n")
            out.flush()
            os.fsync(out.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    dir_fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(dir_fd)  # make the rename itself durable
    finally:
        os.close(dir_fd)


def load_problem(path: str) -> ProblemFile:
    """Read and validate a problem file ``{"problem": {...}[, "metric": {...}]}``."""
    return _decode(path, ProblemFile)


def _decode(path: str, cls: type[T]) -> T:
    data = _read(path)
    try:
        return msgspec.json.decode(data, type=cls)
    except msgspec.ValidationError as err:
        raise QcbrError(f"{path}: {_describe(str(err), data)}") from None
    except msgspec.DecodeError as err:
        raise QcbrError(f"{path}: not valid JSON: {err}") from None


def _read(path: str) -> bytes:
    try:
        with open(path, "rb") as f:
            return f.read()
    except OSError as err:
        raise QcbrError(f"{path}: cannot read: {err.strerror}") from None


def _describe(message: str, data: bytes) -> str:
    """Turn msgspec's ``msg - at `$.cases[3].problem.ball``` into ``case 'c4' (cases[3]) field: msg``."""
    m = _AT.match(message)
    if m is None:
        return message
    msg, path = m["msg"], m["path"]
    where = path.lstrip(".") or "top level"
    c = _CASE.match(path)
    if c is not None:
        i = int(c["i"])
        case_id = _case_id(data, i)
        name = f"case {case_id!r} (cases[{i}])" if case_id is not None else f"cases[{i}]"
        where = f"{name} {c['field']}" if c["field"] else name
    return f"{where}: {_explain(msg, path)}"


def _explain(msg: str, path: str) -> str:
    """Say what was expected when msgspec only says the value is not allowed."""
    bad = re.match(r"^Invalid (?:enum )?value (?P<v>.*)$", msg)
    if bad is None:
        return msg
    value = bad["v"]
    field = re.sub(r"\[\d+\]", "", path).rsplit(".", 1)[-1]
    if field == "action":
        return f"unknown action {value} (expected one of {'|'.join(ACTION_NAMES)})"
    if field == "to":
        return f"unknown pass receiver {value} (expected coordinator or teammateN)"
    if field == "target":
        return f"unknown target {value} (expected ball, goal or a label {_LABEL_HINT})"
    if field == "format":
        return f"unknown format {value} (expected qcbr-casebase/1)"
    return f"unknown label {value} (expected {_LABEL_HINT}; 'eq' is the coordinator itself)"


def _case_id(data: bytes, index: int) -> Any:
    """The id of case ``index`` in the raw document, if it has a string one."""
    try:
        raw = msgspec.json.decode(data)
        case_id = raw["cases"][index]["id"]
    except (msgspec.DecodeError, KeyError, IndexError, TypeError):
        return None
    return case_id if isinstance(case_id, str) else None
