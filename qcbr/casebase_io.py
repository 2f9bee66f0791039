"""Reading and writing case-base and problem files, with one-line errors a user can act on.

- A case-base file is JSON ``{"format": "qcbr-casebase/1", "cases": [...]}`` (see :mod:`qcbr.cases`).
- A learned case-base file (docs/learning.md §5) is ``{"format": "qcbr-casebase/2", "cases": [...],
  "records": {ID: record}, "step": N, "forgotten": N, "evicted": N}``: version 1 plus the
  :class:`~qcbr.credit.CaseRecord` of each case that has one, the learning step, and how many
  cases maintenance has deleted. ``qcbr-casebase/3`` is version 2 whose records may also hold
  credit per scene context (``contexts``); a base without any is written as version 2, so a
  reader of version 2 still reads it. ``qcbr-casebase/4`` is version 3 with the record of the
  reactive play's own plays (``reactive``), written only by a base that keeps one. Every version
  is read everywhere; a version-1 file read as a learned base has every case authored and
  uncredited.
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
from typing import Annotated, Any, Literal, Optional, TypeVar, Union

import msgspec

from qcbr.cases import ACTION_NAMES, Case, CaseBase, MetricScene, Problem
from qcbr.credit import CaseRecord
from qcbr.eopra import DISTANCES, REGIONS
from qcbr.errors import QcbrError
from qcbr.learned import LearnedCaseBase, learned

FORMAT_LEARNED = "qcbr-casebase/2"
FORMAT_CONTEXTS = "qcbr-casebase/3"  # records with credit per context
FORMAT_REACTIVE = "qcbr-casebase/4"  # and the reactive play's record
FORMATS = ("qcbr-casebase/1", FORMAT_LEARNED, FORMAT_CONTEXTS, FORMAT_REACTIVE)


class ProblemFile(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """The contents of a problem file: the qualitative problem and, optionally, its metric scene."""

    problem: Problem
    metric: Optional[MetricScene] = None


class LearnedFile(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """The contents of a ``qcbr-casebase/2``, ``/3`` or ``/4`` file, as written (records in
    case-base order)."""

    format: Literal["qcbr-casebase/2", "qcbr-casebase/3", "qcbr-casebase/4"]
    cases: tuple[Case, ...]
    records: dict[str, CaseRecord] = {}
    step: Annotated[int, msgspec.Meta(ge=0)] = 0
    forgotten: Annotated[int, msgspec.Meta(ge=0)] = 0
    evicted: Annotated[int, msgspec.Meta(ge=0)] = 0
    reactive: Union[CaseRecord, msgspec.UnsetType] = msgspec.UNSET  # unset: not written at all


class _Header(msgspec.Struct):
    """Only the format of a case-base file, to choose the version to decode (other fields ignored)."""

    format: Any = None


_AT = re.compile(r"^(?P<msg>.*) - at `\$(?P<path>[^`]*)`$", re.S)
_CASE = re.compile(r"^\.cases\[(?P<i>\d+)\]\.?(?P<field>.*)$")
T = TypeVar("T")
_LABEL_HINT = f"REGION,DISTANCE with REGION in {'|'.join(REGIONS)} and DISTANCE in {'|'.join(DISTANCES)}"


def load_casebase(path: str) -> CaseBase:
    """Read and validate a case-base file of either version (a version-2 file's records are
    read, checked and left out); any problem raises one QcbrError naming file and field."""
    return load_learned(path).cases


def load_learned(path: str) -> LearnedCaseBase:
    """Read and validate a case-base file of either version with its records (version 1: every
    case authored and uncredited, step 0). A record naming no case is refused like any bad field."""
    data = _read(path)
    try:
        version = msgspec.json.decode(data, type=_Header).format
    except (msgspec.DecodeError, msgspec.ValidationError):
        version = None  # decoding as version 1 says what is wrong
    if version not in FORMATS[1:]:
        return learned(_parse(path, data, CaseBase))
    file = _parse(path, data, LearnedFile)
    if version == FORMAT_LEARNED:
        held = next((k for k, r in file.records.items() if r.contexts), None)
        if held is not None:
            raise QcbrError(f"{path}: records[{held!r}].contexts: credit per context needs "
                            f"format {FORMAT_CONTEXTS!r}, the file says {FORMAT_LEARNED!r}")
    reactive = None if file.reactive is msgspec.UNSET else file.reactive
    if reactive is not None and version != FORMAT_REACTIVE:
        raise QcbrError(f"{path}: reactive: the reactive play's record needs format "
                        f"{FORMAT_REACTIVE!r}, the file says {version!r}")
    try:
        return LearnedCaseBase(cases=CaseBase(cases=file.cases), records=file.records, step=file.step,
                               forgotten=file.forgotten, evicted=file.evicted, reactive=reactive)
    except QcbrError as err:
        raise QcbrError(f"{path}: {err}") from None


def save_casebase(casebase: CaseBase, path: str) -> None:
    """Write ``casebase`` to ``path`` atomically (temporary file in the same folder, fsync, rename),
    indented for people to read."""
    _write_atomic(msgspec.json.format(msgspec.json.encode(casebase), indent=1), path)


def save_learned(base: LearnedCaseBase, path: str) -> None:
    """Write ``base`` as a ``qcbr-casebase/2`` file (``/3`` when a record holds credit per
    context, ``/4`` when the base keeps the reactive play's record), atomically like
    :func:`save_casebase`; the records follow the case-base order, so equal bases give equal
    files. Not indented: a learning robot rewrites its file at every learning step, and at
    thousands of cases indenting took a third of the write and doubled the file
    (``qcbr casebase stats`` is how people read it)."""
    records = {c.id: base.records[c.id] for c in base.cases.cases if c.id in base.records}
    if base.reactive is not None:
        version = FORMAT_REACTIVE
    elif any(r.contexts for r in records.values()):
        version = FORMAT_CONTEXTS
    else:
        version = FORMAT_LEARNED
    file = LearnedFile(format=version, cases=base.cases.cases, records=records, step=base.step,
                       forgotten=base.forgotten, evicted=base.evicted,
                       reactive=msgspec.UNSET if base.reactive is None else base.reactive)
    _write_atomic(msgspec.json.encode(file), path)


def _write_atomic(data: bytes, path: str) -> None:
    folder = os.path.dirname(os.path.abspath(path))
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
    return _parse(path, _read(path), cls)


def _parse(path: str, data: bytes, cls: type[T]) -> T:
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
    if path.startswith(".records[...]"):
        where = _record_key(data) + path[len(".records[...]"):]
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
    if field == "origin":
        return f"unknown origin {value} (expected authored, retained or merged)"
    if field == "format":
        return f"unknown format {value} (expected {' or '.join(FORMATS)})"
    return f"unknown label {value} (expected {_LABEL_HINT}; 'eq' is the coordinator itself)"


def _case_id(data: bytes, index: int) -> Any:
    """The id of case ``index`` in the raw document, if it has a string one."""
    try:
        raw = msgspec.json.decode(data)
        case_id = raw["cases"][index]["id"]
    except (msgspec.DecodeError, KeyError, IndexError, TypeError):
        return None
    return case_id if isinstance(case_id, str) else None


def _record_key(data: bytes) -> str:
    """``records['ID']`` for the first record of the raw document that is not a valid CaseRecord
    (msgspec names a bad dict value ``records[...]``)."""
    try:
        raw = msgspec.json.decode(data)["records"]
        for key, value in raw.items():
            try:
                msgspec.convert(value, CaseRecord)
            except msgspec.ValidationError:
                return f"records[{key!r}]"
    except (msgspec.DecodeError, KeyError, TypeError, AttributeError):
        pass
    return "records[...]"
