"""OPRA_m composition: which relations A∠C are possible given A∠B and B∠C (docs/method.md §3).

Notation (SparQ/GQR): ``i_j`` means B lies in sector i of A and A in sector j of B; ``s_k`` means A
and B share a position and B's heading lies in sector k of A's. For ``A i_j B`` and ``B k_l C``
with A ≠ C, ``A s_t C`` is possible iff there are discretised interior angles u, v, w (at A, B, C)
with ``turn(u, -i, s) ∧ turn(v, -k, j) ∧ turn(w, -t, l) ∧ triangle(u, v, w)`` (Mossakowski and
Moratz, with the strict ``<`` in ``turn`` that reproduces the published SparQ/GQR tables).
A = C is possible iff k = j, giving ``s_q`` for q in i ⊖ l; relations with a shared position
compose by qualitative addition of sectors.

Two implementations of the same definition:

- :func:`compose` evaluates it with small boolean numpy products over precomputed ``turn`` and
  ``triangle`` tensors; :func:`compose_sectors` is the same evaluation for disjunctions of sectors
  (used by reuse). This is the production path for a single query with no table at hand.
- :func:`compose_reference` is the definition read literally, in pure Python loops: a reference for
  tests and for the benchmark of the vectorised table (:mod:`qcbr.composition_table`).
"""

from __future__ import annotations

from functools import lru_cache
from typing import Iterable

import numpy as np

from qcbr.eopra import M, converse, parse_relation
from qcbr.errors import QcbrError

#: Largest granularity served: the tensors grow as (4m)³.
MAX_M = 32

__all__ = [
    "compose",
    "compose_reference",
    "compose_sectors",
    "converse",
    "qualitative_sum",
    "turn",
    "triangle",
]


def turn(a: int, b: int, c: int, m: int) -> bool:
    """Whether three discretised angles (sectors mod 4m) can sum to a whole number of turns.

    An even sector 2k is the exact angle k·π/m, an odd one the open wedge around it, so the sum of
    the angles ranges over an open interval of half-width ``n_odd`` half-steps around the summed
    index: a full turn is possible iff the summed index is within it (exactly 0 if all are rays).
    """
    n = 4 * m
    d = ((a + b + c + 2 * m) % n) - 2 * m
    n_odd = (a & 1) + (b & 1) + (c & 1)
    return abs(d) < n_odd or (n_odd == 0 and d == 0)


def _sign(d: int, m: int) -> int:
    d %= 4 * m
    if d in (0, 2 * m):
        return 0
    return 1 if d < 2 * m else -1


def triangle(u: int, v: int, w: int, m: int) -> bool:
    """Whether u, v, w can be the signed interior angles of a triangle (or a collinear triple)."""
    return (
        turn(u, v, w - 2 * m, m)
        and (u, v, w) != (2 * m, 2 * m, 2 * m)
        and _sign(u, m) == _sign(v, m) == _sign(w, m)
    )


def qualitative_sum(p: int, q: int, m: int) -> tuple[int, ...]:
    """The sectors p ⊕ q (mod 4m): the sum itself if p or q is a ray, else the sum and its neighbours."""
    n = 4 * m
    if p % 2 == 0 or q % 2 == 0:
        return ((p + q) % n,)
    return ((p + q - 1) % n, (p + q) % n, (p + q + 1) % n)


@lru_cache(maxsize=None)
def algebra_tensors(m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``turn[a, b, c]``, ``triangle[u, v, w]`` and ``add[p, q, r]`` (r ∈ p ⊕ q) as boolean arrays.

    Built with numpy over all index triples; arrays are read-only because they are shared.
    """
    if not 1 <= m <= MAX_M:
        raise QcbrError(f"granularity m must be an integer in 1..{MAX_M}, got {m}")
    n = 4 * m
    a, b, c = np.meshgrid(np.arange(n), np.arange(n), np.arange(n), indexing="ij")
    turn_t = _turn_array(a, b, c, m)
    sign = np.where(np.isin(np.arange(n), (0, 2 * m)), 0, np.where(np.arange(n) < 2 * m, 1, -1))
    tri = (
        _turn_array(a, b, (c - 2 * m) % n, m)
        & ~((a == 2 * m) & (b == 2 * m) & (c == 2 * m))
        & (sign[a] == sign[b])
        & (sign[b] == sign[c])
    )
    s = a + b
    either_ray = (a % 2 == 0) | (b % 2 == 0)
    diff = (c - s) % n
    add = np.where(either_ray, diff == 0, np.isin(diff, (0, 1, n - 1)))
    for t in (turn_t, tri, add):
        t.flags.writeable = False
    return turn_t, tri, add


def _turn_array(a: np.ndarray, b: np.ndarray, c: np.ndarray, m: int) -> np.ndarray:
    n = 4 * m
    d = ((a + b + c + 2 * m) % n) - 2 * m
    n_odd = (a & 1) + (b & 1) + (c & 1)
    return (np.abs(d) < n_odd) | ((n_odd == 0) & (d == 0))


def compose_sectors(
    i: int, j: int, ks: Iterable[int], ls: Iterable[int], m: int = M
) -> np.ndarray:
    """For ``A i_j B`` and ``B k_l C`` with k in ``ks`` and l in ``ls``, the possible ``A s_t C``, A ≠ C.

    Returns a boolean ``(4m, 4m)`` array indexed ``[s, t]``: the union of the compositions with each
    ``k_l``. The existential over (k, l) folds into the one over the angles at B and C, because the
    condition on v involves only k and the one on w only l.
    """
    turn_t, tri, _ = algebra_tensors(m)
    n = 4 * m
    ks = np.fromiter(ks, dtype=np.intp)
    ls = np.fromiter(ls, dtype=np.intp)
    at_a = turn_t[:, (-i) % n, :]  # [u, s]
    at_b = turn_t[:, (-ks) % n, j].any(axis=1)  # [v]
    neg_t = (-np.arange(n)) % n
    at_c = turn_t[:, neg_t[:, None], ls[None, :]].any(axis=2)  # [w, t]
    corners = tri[:, at_b, :].any(axis=1).astype(np.int32)  # [u, w]
    return (at_a.T.astype(np.int32) @ corners @ at_c.astype(np.int32)) > 0


def compose(r1: str, r2: str, m: int = M) -> frozenset[str]:
    """The composition ``r1 ∘ r2`` of two OPRA_m base relations: every possible ``A∠C``.

    ``r1`` is A∠B and ``r2`` is B∠C, named ``i_j`` or ``s_k``; a bad name raises QcbrError.
    """
    algebra_tensors(m)  # checks m
    kind1, i, j = parse_relation(r1, m)
    kind2, k, l = parse_relation(r2, m)
    if kind1 == "s" and kind2 == "s":
        return frozenset(f"s_{r}" for r in qualitative_sum(i, k, m))
    if kind1 == "s":  # A = B: C is where it is from B, turned by A's heading
        return frozenset(f"{t}_{l}" for t in qualitative_sum(k, i, m))
    if kind2 == "s":  # B = C: A is seen from C as from B, turned by C's heading
        return frozenset(f"{i}_{s}" for s in qualitative_sum(j, -k % (4 * m), m))
    s, t = np.nonzero(compose_sectors(i, j, (k,), (l,), m))
    out = {f"{a}_{b}" for a, b in zip(s.tolist(), t.tolist())}
    if k == j:
        out.update(f"s_{q}" for q in qualitative_sum(i, -l % (4 * m), m))
    return frozenset(out)


def compose_reference(r1: str, r2: str, m: int = M) -> frozenset[str]:
    """:func:`compose` computed from the definition with plain loops (for tests and benchmarks).

    Algorithm 2 of the paper: every (s, t) for which some triangle (u, v, w) satisfies the three
    ``turn`` conditions, plus the same-position relations.
    """
    n = 4 * m
    kind1, i, j = parse_relation(r1, m)
    kind2, k, l = parse_relation(r2, m)
    if kind1 == "s" and kind2 == "s":
        return frozenset(f"s_{r}" for r in qualitative_sum(i, k, m))
    if kind1 == "s":
        return frozenset(f"{t}_{l}" for t in qualitative_sum(k, i, m))
    if kind2 == "s":
        return frozenset(f"{i}_{s}" for s in qualitative_sum(j, n - k, m))
    out: set[str] = set()
    at_b = [v for v in range(n) if turn(v, -k, j, m)]
    for s in range(n):
        at_a = [u for u in range(n) if turn(u, -i, s, m)]
        for t in range(n):
            at_c = [w for w in range(n) if turn(w, -t, l, m)]
            if any(triangle(u, v, w, m) for u in at_a for v in at_b for w in at_c):
                out.add(f"{s}_{t}")
    if k == j:
        out.update(f"s_{q}" for q in qualitative_sum(i, n - l, m))
    return frozenset(out)
