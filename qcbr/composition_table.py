"""The whole OPRA_m composition table: built vectorised, cached on disk, exported for GQR.

An entry is the composition of two base relations, stored as a bitset over the relation index of
:func:`qcbr.eopra.relation_names` (``i_j`` row-major, then ``s_0 .. s_(4m-1)``): bit r of entry
(r1, r2) is word ``r // 64``, bit ``r % 64``. The table is a ``uint64`` array of shape
``(R, R, ceil(R / 64))`` with R = (4m)² + 4m, so a query is an index plus a decode.

Cache: one file per m under :func:`default_cache_dir`, named with the format version, holding a
JSON header line (format, version, m, shape, sha256 of the payload) and the raw little-endian words.
It is written atomically (temporary file, fsync, rename); a file that is unreadable, truncated, of
another version or whose digest does not match is rebuilt, never trusted.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from qcbr.composition import algebra_tensors
from qcbr.eopra import converse, parse_relation, relation_count, relation_names
from qcbr.errors import QcbrError

FORMAT = "qcbr-opra-composition"
FORMAT_VERSION = 1  # bump whenever the algebra or the layout changes: old cache files are ignored
#: Largest granularity of a whole table: its size grows as (4m)⁴ (m = 8 is about 150 MB).
MAX_TABLE_M = 8


def default_cache_dir() -> Path:
    """``$QCBR_CACHE_DIR``, else ``$XDG_CACHE_HOME/qcbr``, else ``~/.cache/qcbr``."""
    if os.environ.get("QCBR_CACHE_DIR"):
        return Path(os.environ["QCBR_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "qcbr"


def build_bits(m: int) -> np.ndarray:
    """The composition table for OPRA_m as packed bitsets, ``(R, R, words)`` little-endian uint64.

    Every entry of two ``i_j`` relations is ``Uᵢᵀ · A_kj · W_l > 0`` (boolean matrix products over
    the angles u at A and w at C, with v at B folded into ``A_kj``), computed for all (j, k, l) of
    one i at a time with two float32 matrix products; entries involving a shared position come from
    the qualitative-addition tensor.
    """
    if not 1 <= m <= MAX_TABLE_M:
        raise QcbrError(f"a whole composition table needs m in 1..{MAX_TABLE_M}, got {m}")
    turn_t, tri, add = algebra_tensors(m)
    n = 4 * m
    r = relation_count(m)
    nn = n * n
    words = -(-r // 64)
    neg = (-np.arange(n)) % n
    # at_a[i, u, s] = turn(u, -i, s); at_b[k, j, v] = turn(v, -k, j); at_c[l, w, t] = turn(w, -t, l)
    at_a = turn_t[:, neg, :].transpose(1, 0, 2).astype(np.float32)
    at_b = turn_t[:, neg, :].transpose(1, 2, 0)
    at_c = turn_t[:, neg, :].transpose(2, 0, 1).astype(np.float32)
    # corners[k, j, u, w] = some v with turn(v, -k, j) and triangle(u, v, w)
    corners = at_b.reshape(nn, n).astype(np.float32) @ tri.transpose(1, 0, 2).reshape(n, nn).astype(
        np.float32
    )
    corners_uw = (corners.reshape(n, n, n, n) > 0).transpose(2, 0, 1, 3).reshape(n, nn * n)
    corners_uw = corners_uw.astype(np.float32)  # [u, (k j w)]
    at_c_flat = at_c.transpose(1, 0, 2).reshape(n, nn)  # [w, (l t)]
    sub = add[:, neg, :]  # sub[p, q, r]: r ∈ p ⊖ q
    jj, ll = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")

    bits = np.zeros((r, r, words), dtype="<u8")
    for i in range(n):
        block = np.zeros((n, r, r), dtype=bool)  # [j, r2, r3] for r1 = i_j
        b = (at_a[i].T @ corners_uw).reshape(n * nn, n)  # [(s k j), w]
        ijkl = (b @ at_c_flat).reshape(n, n, n, n, n) > 0  # [s, k, j, l, t]
        block[:, :nn, :nn] = ijkl.transpose(2, 1, 3, 0, 4).reshape(n, nn, nn)
        block[jj, jj * n + ll, nn:] = sub[i][ll]  # A = C when k = j: s_q, q ∈ i ⊖ l
        block[:, nn:, i * n:(i + 1) * n] = sub  # i_j ∘ s_p = {i_s : s ∈ j ⊖ p}
        bits[i * n:(i + 1) * n] = _pack(block, words)
    same = np.zeros((n, r, r), dtype=bool)  # [p, r2, r3] for r1 = s_p
    p, k, l, t = np.meshgrid(*(np.arange(n),) * 4, indexing="ij")
    same[p, k * n + l, t * n + l] = add[k, p, t]  # s_p ∘ k_l = {t_l : t ∈ k ⊕ p}
    same[:, nn:, nn:] = add  # s_p ∘ s_q = {s_r : r ∈ p ⊕ q}
    bits[nn:] = _pack(same, words)
    bits.flags.writeable = False
    return bits


def _pack(block: np.ndarray, words: int) -> np.ndarray:
    packed = np.packbits(block, axis=-1, bitorder="little")
    pad = words * 8 - packed.shape[-1]
    packed = np.pad(packed, [(0, 0)] * (packed.ndim - 1) + [(0, pad)])
    return packed.view("<u8")


class CompositionTable:
    """The OPRA_m composition table in memory: warm queries by index and GQR export."""

    def __init__(self, m: int, bits: np.ndarray) -> None:
        r = relation_count(m)
        if bits.shape != (r, r, -(-r // 64)) or bits.dtype != np.dtype("<u8"):
            raise QcbrError(f"composition bitsets for m={m} must be uint64 {(r, r, -(-r // 64))}")
        self.m = m
        self.bits = bits
        self.names = relation_names(m)
        self._index = {name: i for i, name in enumerate(self.names)}

    @classmethod
    def build(cls, m: int) -> CompositionTable:
        """Build the table in memory (vectorised; seconds at m = 6)."""
        return cls(m, build_bits(m))

    @classmethod
    def load_or_build(cls, m: int, cache_dir: Path | None = None) -> CompositionTable:
        """The cached table for m, rebuilt and rewritten when missing, stale or corrupt."""
        path = cache_path(m, cache_dir)
        bits = _read_cache(path, m)
        if bits is None:
            bits = build_bits(m)
            _write_cache(path, m, bits)
        return cls(m, bits)

    def index(self, name: str) -> int:
        """The relation index of a name; a bad name raises QcbrError."""
        index = self._index.get(name)
        if index is None:
            parse_relation(name, self.m)  # every name it accepts is in the table: this raises
        return index

    def entry_indices(self, i1: int, i2: int) -> np.ndarray:
        """The relation indices in the composition of relations ``i1`` and ``i2`` (ascending)."""
        row = np.unpackbits(self.bits[i1, i2].view(np.uint8), bitorder="little")
        return np.flatnonzero(row[: len(self.names)])

    def compose(self, r1: str, r2: str) -> frozenset[str]:
        """``r1 ∘ r2`` (A∠B then B∠C gives A∠C) looked up in the table."""
        names = self.names
        return frozenset(names[k] for k in self.entry_indices(self.index(r1), self.index(r2)))

    def gqr_comp(self) -> str:
        """The table in GQR's ``.comp`` format: one ``r1 : r2 :: (r3 r4 ... )`` line per pair.

        Relation names are GQR's own for its ``opra1``/``opra2`` calculi (``i_j`` and ``s_k``);
        lines follow our relation index order, members ascending in that order.
        """
        names = self.names
        r = len(names)
        lines = []
        for a in range(r):
            row = np.unpackbits(self.bits[a].view(np.uint8), axis=-1, bitorder="little")[:, :r]
            for b in range(r):
                members = " ".join(names[k] for k in np.flatnonzero(row[b]))
                lines.append(f"{names[a]} : {names[b]} :: ({members} )\n")
        return "".join(lines)

    def gqr_conv(self) -> str:
        """The converse table in GQR's ``.conv`` format: ``r :: converse`` per relation."""
        return "".join(f"{name} :: {converse(name, self.m)}\n" for name in self.names)


def cache_path(m: int, cache_dir: Path | None = None) -> Path:
    """Where the table for m lives: the version is in the name so versions never collide."""
    return (cache_dir or default_cache_dir()) / f"opra{m}-composition-v{FORMAT_VERSION}.bin"


def _header(m: int, bits: np.ndarray) -> dict:
    return {
        "format": FORMAT,
        "version": FORMAT_VERSION,
        "m": m,
        "shape": list(bits.shape),
        "sha256": hashlib.sha256(bits.tobytes()).hexdigest(),
    }


def _read_cache(path: Path, m: int) -> np.ndarray | None:
    try:
        data = path.read_bytes()
    except OSError:
        return None
    head, sep, payload = data.partition(b"\n")
    try:
        header = json.loads(head)
    except ValueError:
        return None
    r = relation_count(m)
    shape = [r, r, -(-r // 64)]
    if not sep or not isinstance(header, dict) or any(
        header.get(key) != value
        for key, value in (("format", FORMAT), ("version", FORMAT_VERSION), ("m", m), ("shape", shape))
    ):
        return None
    if len(payload) != 8 * r * r * shape[2] or hashlib.sha256(payload).hexdigest() != header.get("sha256"):
        return None
    bits = np.frombuffer(payload, dtype="<u8").reshape(shape)
    return bits  # frombuffer over bytes is read-only already


def _write_cache(path: Path, m: int, bits: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    header = json.dumps(_header(m, bits)).encode() + b"\n"
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(header)
            f.write(bits.tobytes())
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
