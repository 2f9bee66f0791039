"""An independent oracle for OPRA_m composition: enumerate configurations on an angle lattice.

It shares nothing with ``qcbr.composition`` (no ``turn``, no ``triangle``, no qualitative
addition): it places three oriented points A, B, C, reads their sectors with integer arithmetic and
records which relation A∠C occurs with each pair (A∠B, B∠C).

Angles are integers in units of π/N with N = m·L (L = ``refinement``), so a full turn is 2N; a
bearing q lies on ray 2k when q = k·L and in the open wedge 2k+1 otherwise. With A at the origin and
B at distance 1 straight ahead (every configuration can be rotated and scaled to this), C is given
by its directions from A (α) and from B (β): the rays A + r·e(α) and B + q·e(β) meet at r, q > 0
iff sin α, sin β and sin(β − α) share a non-zero sign, and sin(kπ/N) has the sign of k mod 2N
against N, an integer test. Collinear C (behind A, between A and B, beyond B) and every coincidence
(A = B, B = C, A = C, all three) are listed explicitly. Headings run over all 2N lattice angles.

Why L = 8 is fine enough: a set of configurations with given sectors is cut out by constraints
x − y ∈ (open or closed interval) on the angles 0, hA, hB, hC, α, β, with end points on multiples
of π/m. Such a difference system with strict bounds, if feasible, has a solution whose values are
multiples of π/(m·L) as soon as L exceeds the length of any cycle (here 6 nodes), so L ≥ 7 suffices.
The tests also check that L = 16 gives the same table.

Headings at the three points are independent, so for a fixed shape the triples that occur are all
combinations of the pairs each point sees: (i, s) at A, (j, k) at B, (l, t) at C.
"""

from __future__ import annotations

import numpy as np


class Oracle:
    """Brute-force OPRA_m composition for one m; relation index ``i*n + j`` for i_j, ``n² + k`` for s_k."""

    def __init__(self, m: int, refinement: int = 8) -> None:
        self.m = m
        self.n = 4 * m
        self.L = refinement
        self.N = m * refinement
        self.count = self.n * self.n + self.n
        self.pairs_a, self.pairs_b, self.pairs_c = self._distinct_shapes()
        self.coincident = self._coincident_triples()

    def sector(self, q: np.ndarray) -> np.ndarray:
        """The OPRA_m sector of lattice bearings q (any integers)."""
        q = np.mod(q, 2 * self.N)
        return np.where(q % self.L == 0, 2 * (q // self.L), 2 * (q // self.L) + 1)

    def _sin_sign(self, q: np.ndarray) -> np.ndarray:
        q = np.mod(q, 2 * self.N)
        return np.where(q % self.N == 0, 0, np.where(q < self.N, 1, -1))

    def _distinct_shapes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per shape of three distinct points, which sector pairs each point can see (boolean n×n)."""
        N, n = self.N, self.n
        alpha, beta = np.meshgrid(np.arange(2 * N), np.arange(2 * N), indexing="ij")
        sa, sb, sab = self._sin_sign(alpha), self._sin_sign(beta), self._sin_sign(beta - alpha)
        proper = (sa != 0) & (sa == sb) & (sb == sab)
        shapes = [(int(a), int(b)) for a, b in zip(alpha[proper], beta[proper])]
        shapes += [(N, N), (0, N), (0, 0)]  # C behind A, between A and B, beyond B
        h = np.arange(2 * N)
        seen_a, seen_b, seen_c = [], [], []
        for a, b in shapes:
            # direction A->B is 0, B->A is N, A->C is a, C->A is a+N, B->C is b, C->B is b+N
            seen_a.append(self._pairs(self.sector(0 - h), self.sector(a - h)))  # (i, s)
            seen_b.append(self._pairs(self.sector(N - h), self.sector(b - h)))  # (j, k)
            seen_c.append(self._pairs(self.sector(b + N - h), self.sector(a + N - h)))  # (l, t)
        stacked = np.stack([np.stack(seen_a), np.stack(seen_b), np.stack(seen_c)], axis=1)
        unique = np.unique(stacked.reshape(len(shapes), -1), axis=0).reshape(-1, 3, n, n)
        return unique[:, 0], unique[:, 1], unique[:, 2]

    def _pairs(self, first: np.ndarray, second: np.ndarray) -> np.ndarray:
        out = np.zeros((self.n, self.n), dtype=bool)
        out[first, second] = True
        return out

    def _coincident_triples(self) -> dict[tuple[int, int], set[int]]:
        """A∠C indices per (A∠B, B∠C) over all headings when at least two points coincide."""
        N, n = self.N, self.n
        ha, hb, hc = np.meshgrid(*(np.arange(2 * N),) * 3, indexing="ij")
        sec = self.sector

        def apart(i, j):
            return i * n + j

        def same(k):
            return n * n + k

        configs = [
            # A = B, C ahead along direction 0 from both
            (same(sec(hb - ha)), apart(sec(0 - hb), sec(N - hc)), apart(sec(0 - ha), sec(N - hc))),
            # B = C, both ahead of A along direction 0
            (apart(sec(0 - ha), sec(N - hb)), same(sec(hc - hb)), apart(sec(0 - ha), sec(N - hc))),
            # A = C, B ahead of both along direction 0
            (apart(sec(0 - ha), sec(N - hb)), apart(sec(N - hb), sec(0 - hc)), same(sec(hc - ha))),
            # A = B = C
            (same(sec(hb - ha)), same(sec(hc - hb)), same(sec(hc - ha))),
        ]
        triples: dict[tuple[int, int], set[int]] = {}
        for r1, r2, r3 in configs:
            keys = np.unique((r1.ravel() * self.count + r2.ravel()) * self.count + r3.ravel())
            r12, r3s = np.divmod(keys, self.count)
            r1s, r2s = np.divmod(r12, self.count)
            for a, b, c in zip(r1s.tolist(), r2s.tolist(), r3s.tolist()):
                triples.setdefault((a, b), set()).add(c)
        return triples

    def table(self) -> np.ndarray:
        """The whole table as booleans ``[r1, r2, r3]`` (memory (4m)^6: meant for m ≤ 4)."""
        return np.concatenate([self.rows(first) for first in range(self.n + 1)])

    def rows(self, first: int) -> np.ndarray:
        """Booleans ``[r1, r2, r3]`` for the rows r1 = ``first_j`` (j = 0..n-1), or for every
        ``s_p`` when ``first`` is n."""
        n, nn = self.n, self.n * self.n
        out = np.zeros((n, self.count, self.count), dtype=bool)
        if first < n:
            pc = self.pairs_c.reshape(len(self.pairs_c), nn).astype(np.float32)  # [c, (l t)]
            x = self.pairs_a[:, first, :, None, None] & self.pairs_b[:, None, :, :]  # [c, s, j, k]
            hits = (x.reshape(len(x), -1).astype(np.float32).T @ pc) > 0  # [(s j k), (l t)]
            hits = hits.reshape(n, n, n, n, n).transpose(1, 2, 3, 0, 4)  # [j, k, l, s, t]
            out[:, :nn, :nn] = hits.reshape(n, nn, nn)
        start = first * n
        for (r1, r2), r3s in self.coincident.items():
            if start <= r1 < start + n:
                out[r1 - start, r2, sorted(r3s)] = True
        return out

    def entry(self, r1: int, r2: int) -> frozenset[int]:
        """The relation indices of one composition ``r1 ∘ r2``."""
        n, nn = self.n, self.n * self.n
        out = set(self.coincident.get((r1, r2), ()))
        if r1 < nn and r2 < nn:
            i, j = divmod(r1, n)
            k, l = divmod(r2, n)
            ok = self.pairs_b[:, j, k]
            hits = self.pairs_a[ok, i, :].astype(np.int32).T @ self.pairs_c[ok, l, :].astype(np.int32)
            s, t = np.nonzero(hits)
            out.update((s * n + t).tolist())
        return frozenset(out)
