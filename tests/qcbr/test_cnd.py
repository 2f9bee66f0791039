"""The conceptual neighbourhood diagram: BFS matrix against the closed form of docs/method.md §2."""

import numpy as np
from hypothesis import given, settings, strategies as st

from qcbr.cnd import CND_MAX_DIST, cnd_distance, distance_matrix, neighbours
from qcbr.eopra import DISTANCES, EQ, LABELS, REGIONS


def closed_form(a: str, b: str) -> int:
    """d = min(g + |r1 - r2|, r1 + r2 + 2) with region gap g; d(eq, (., r)) = r + 1."""
    if a == b:
        return 0
    if EQ in (a, b):
        other = b if a == EQ else a
        return DISTANCES.index(other.split(",")[1]) + 1
    (ra, da), (rb, db) = a.split(","), b.split(",")
    gap = abs(REGIONS.index(ra) - REGIONS.index(rb))
    gap = min(gap, len(REGIONS) - gap)
    r1, r2 = DISTANCES.index(da), DISTANCES.index(db)
    return min(gap + abs(r1 - r2), r1 + r2 + 2)


def test_bfs_matrix_equals_the_closed_form_everywhere():
    d = distance_matrix()
    expected = np.array([[closed_form(a, b) for b in LABELS] for a in LABELS])
    assert d.shape == (49, 49) and d.dtype == np.uint8
    np.testing.assert_array_equal(d, expected)


def test_matrix_is_symmetric_with_zero_diagonal_and_read_only():
    d = distance_matrix()
    np.testing.assert_array_equal(d, d.T)
    assert (np.diag(d) == 0).all() and (d[~np.eye(49, dtype=bool)] > 0).all()
    assert not d.flags.writeable


def test_max_distance_is_eight():
    assert int(distance_matrix().max()) == CND_MAX_DIST == 8
    assert cnd_distance("f,ft", "b,c") == 8
    assert cnd_distance("f,ft", "b,ft") == 4  # around the ring


def test_graph_edges():
    adj = neighbours()
    assert set(adj[EQ]) == {f"{r},vc" for r in REGIONS}
    assert set(adj["f,m"]) == {"lf,m", "rf,m", "f,c", "f,f"}
    assert set(adj["l,ft"]) == {"lf,ft", "lb,ft", "l,vf"}
    assert all(a in adj[b] for a in LABELS for b in adj[a])


def test_examples_of_the_paper_figure():
    assert cnd_distance("l,c", "l,c") == 0
    assert cnd_distance("f,vc", "lf,vc") == 1
    assert cnd_distance("f,vc", "b,vc") == 2  # through eq, not around the ring
    assert cnd_distance(EQ, "r,ft") == 6


label = st.sampled_from(LABELS)


@settings(deadline=None)  # a loaded machine must not fail a correct test
@given(label, label)
def test_symmetry(a, b):
    assert cnd_distance(a, b) == cnd_distance(b, a)


@settings(deadline=None)  # a loaded machine must not fail a correct test
@given(label, label, label)
def test_triangle_inequality(a, b, c):
    assert cnd_distance(a, c) <= cnd_distance(a, b) + cnd_distance(b, c)
