"""The conceptual neighbourhood diagram (CND) of the 49 EOPRA_6 labels and its distances.

Nodes are :data:`qcbr.eopra.LABELS`. Edges join labels of the same distance class in adjacent
regions on the ring f-lf-l-lb-b-rb-r-rf-f, labels of the same region in adjacent distance classes,
and ``eq`` with each ``*,vc``. The distance of two labels is the length of the shortest path,
computed once by breadth-first search (docs/method.md §2).
"""

from __future__ import annotations

from collections import deque
from functools import lru_cache

import numpy as np

from qcbr.eopra import DISTANCES, EQ, LABEL_INDEX, LABELS, REGIONS, label_index

CND_MAX_DIST = 8


def neighbours() -> dict[str, tuple[str, ...]]:
    """The adjacency of the CND: each label's direct conceptual neighbours."""
    adj: dict[str, set[str]] = {name: set() for name in LABELS}

    def join(a: str, b: str) -> None:
        adj[a].add(b)
        adj[b].add(a)

    nr, nd = len(REGIONS), len(DISTANCES)
    for ri, region in enumerate(REGIONS):
        join(EQ, f"{region},{DISTANCES[0]}")
        for di, dist in enumerate(DISTANCES):
            join(f"{region},{dist}", f"{REGIONS[(ri + 1) % nr]},{dist}")
            if di + 1 < nd:
                join(f"{region},{dist}", f"{region},{DISTANCES[di + 1]}")
    return {name: tuple(sorted(adj[name], key=LABEL_INDEX.__getitem__)) for name in LABELS}


@lru_cache(maxsize=1)
def distance_matrix() -> np.ndarray:
    """The 49 x 49 shortest-path matrix (``uint8``, read-only), rows and columns in LABELS order."""
    adj = neighbours()
    n = len(LABELS)
    out = np.full((n, n), 255, dtype=np.uint8)
    for src in range(n):
        out[src, src] = 0
        queue = deque([LABELS[src]])
        while queue:
            here = queue.popleft()
            d = out[src, LABEL_INDEX[here]]
            for nxt in adj[here]:
                k = LABEL_INDEX[nxt]
                if out[src, k] == 255:
                    out[src, k] = d + 1
                    queue.append(nxt)
    out.setflags(write=False)
    return out


def cnd_distance(a: str, b: str) -> int:
    """The CND distance between two labels."""
    return int(distance_matrix()[label_index(a), label_index(b)])
