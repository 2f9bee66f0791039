"""Recording a trial's truth stream to a JSON Lines file, and reading it back.

One file per trial: a ``header`` line (format, scenario, seed, trial, control period), one
``truth`` line per tick, and an ``outcome`` line when the trial ended (absent if it was aborted).
Lines are flushed as they are written, so a recording of a crashed run is readable up to the
crash. The file is named ``truth-<scenario>-s<seed>-t<trial>.jsonl`` in the folder given.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import msgspec

from cross.messages import Truth

FORMAT = "sim-truth/1"


class Header(msgspec.Struct, tag="header", kw_only=True):
    format: Literal["sim-truth/1"] = FORMAT
    scenario: str
    seed: int
    trial: int
    dt_s: float
    attacking_team: str = "blue"


class TruthLine(msgspec.Struct, tag="truth", kw_only=True):
    truth: Truth


class OutcomeLine(msgspec.Struct, tag="outcome", kw_only=True):
    outcome: str
    t_outcome_s: float


Line = Header | TruthLine | OutcomeLine


class Recording(msgspec.Struct, kw_only=True):
    """A recording read back: its header, every truth sample, and the outcome if it ended."""

    header: Header
    truths: list[Truth]
    outcome: OutcomeLine | None = None


class RecordingError(Exception):
    """A file that is not a truth recording; the message is one line naming file and line."""


def recording_path(folder: Path, scenario: str, seed: int, trial: int) -> Path:
    return folder / f"truth-{scenario}-s{seed}-t{trial}.jsonl"


class TruthRecorder:
    """Writes one trial's recording; use as a context manager."""

    def __init__(self, path: Path, header: Header) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._file = path.open("wb")
        self._encoder = msgspec.json.Encoder()
        self._write(header)

    def _write(self, line: Line) -> None:
        self._file.write(self._encoder.encode(line) + b"\n")
        self._file.flush()

    def truth(self, truth: Truth) -> None:
        self._write(TruthLine(truth=truth))

    def outcome(self, outcome: str, t_outcome_s: float) -> None:
        self._write(OutcomeLine(outcome=outcome, t_outcome_s=t_outcome_s))

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> TruthRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_recording(path: Path) -> Recording:
    """The recording in ``path``; raises :class:`RecordingError` if it is not one."""
    decoder = msgspec.json.Decoder(Line)
    try:
        raw_lines = path.read_bytes().splitlines()
    except OSError as error:
        raise RecordingError(f"{path}: cannot read: {error.strerror}") from None
    header, truths, outcome = None, [], None
    for number, raw in enumerate(raw_lines, start=1):
        try:
            line = decoder.decode(raw)
        except msgspec.DecodeError as error:
            raise RecordingError(f"{path}:{number}: {error}") from None
        if isinstance(line, Header):
            header = line
        elif header is None:
            raise RecordingError(f"{path}:{number}: expected the header line first")
        elif isinstance(line, TruthLine):
            truths.append(line.truth)
        else:
            outcome = line
    if header is None:
        raise RecordingError(f"{path}: empty, expected a {FORMAT} header line")
    return Recording(header=header, truths=truths, outcome=outcome)
