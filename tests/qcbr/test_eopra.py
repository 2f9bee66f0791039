"""EOPRA_6 sectors, regions, distance classes, labels and OPRA_m relations (docs/method.md §1)."""

import math

import pytest
from hypothesis import given, settings, strategies as st

from qcbr import eopra
from qcbr.errors import QcbrError

STEP = math.pi / 6  # one OPRA_6 ray every 30 degrees


@pytest.mark.parametrize("k", range(12))
def test_every_ray_is_an_even_sector(k):
    assert eopra.sector(k * STEP) == 2 * k


@pytest.mark.parametrize("k", range(12))
def test_open_wedges_are_odd_sectors(k):
    assert eopra.sector(k * STEP + STEP / 2) == 2 * k + 1
    assert eopra.sector(k * STEP + 1e-6) == 2 * k + 1
    assert eopra.sector((k + 1) * STEP - 1e-6) == 2 * k + 1


def test_tolerance_puts_near_bearings_on_the_ray():
    assert eopra.sector(STEP + 5e-10) == 2
    assert eopra.sector(STEP - 5e-10) == 2
    assert eopra.sector(STEP + 1e-7) == 3
    assert eopra.sector(STEP + 1e-7, tol=1e-6) == 2


@pytest.mark.parametrize("m", [1, 2, 6])
def test_the_tolerance_is_as_wide_below_a_ray_as_above_it(m):
    tol = eopra.TOLERANCE_RAD
    assert eopra.sector(tol, m) == eopra.sector(-tol, m) == 0  # -tol wrapped is 2 pi - tol, rounded
    assert eopra.sector(-tol, m, tol=0.0) == 4 * m - 1 and eopra.sector(tol, m, tol=0.0) == 1


def test_negative_bearings_are_to_the_right():
    assert eopra.sector(-STEP / 2) == 23
    assert eopra.sector(-STEP) == 22
    assert eopra.sector(-math.pi) == 12
    assert eopra.sector(2 * math.pi) == 0


def test_other_granularities():
    # OPRA_m has 2m rays, pi/m apart: m = 1 has the heading ray, the back ray and two halves
    assert eopra.sector(math.pi / 2, m=1) == 1
    assert eopra.sector(math.pi, m=1) == 2
    assert eopra.sector(-0.1, m=1) == 3
    assert eopra.sector(math.pi / 2, m=2) == 2
    assert eopra.sector(math.pi / 4, m=2) == 1
    with pytest.raises(QcbrError):
        eopra.sector(0.0, m=0)


def test_region_table():
    table = {"f": (23, 0, 1), "lf": (2, 3, 4), "l": (5, 6, 7), "lb": (8, 9, 10),
             "b": (11, 12, 13), "rb": (14, 15, 16), "r": (17, 18, 19), "rf": (20, 21, 22)}
    for region, sectors in table.items():
        for s in sectors:
            assert eopra.region_of_sector(s) == region
    with pytest.raises(QcbrError):
        eopra.region_of_sector(24)


def test_distance_boundaries_belong_to_the_nearer_class():
    bounds = [(1 / 3, "vc", "c"), (2 / 3, "c", "m"), (1.0, "m", "f"), (1.5, "f", "vf"),
              (3.0, "vf", "ft")]
    for b, inner, outer in bounds:
        assert eopra.distance_class(b) == inner
        assert eopra.distance_class(b + 1e-9) == outer
        assert eopra.distance_class(2 * b, delta_m=2.0) == inner
    assert eopra.distance_class(0.0) == "vc"
    assert eopra.distance_class(1e6) == "ft"


def test_distance_bounds_match_the_classes():
    for name in eopra.DISTANCES:
        lo, hi = eopra.distance_bounds(name)
        assert eopra.distance_class(hi if math.isfinite(hi) else lo + 1) == name
        if lo > 0:
            assert eopra.distance_class(lo) != name


@pytest.mark.parametrize("bad", [-0.1, float("nan")])
def test_bad_distances(bad):
    with pytest.raises(QcbrError):
        eopra.distance_class(bad)
    with pytest.raises(QcbrError):
        eopra.distance_class(1.0, delta_m=0.0)


def test_label_examples():
    me = (0.0, 0.0, 0.0)
    assert eopra.label(me, (0.2, 0.0)) == "f,vc"
    assert eopra.label(me, (0.0, 2.0)) == "l,vf"
    assert eopra.label(me, (-5.0, 0.0)) == "b,ft"
    assert eopra.label(me, (0.3, -0.3)) == "rf,c"
    assert eopra.label(me, (0.0, 0.0)) == "eq"
    # heading pi/2: a point straight ahead in the field's +y direction is "f"
    assert eopra.label((1.0, 1.0, math.pi / 2), (1.0, 2.2)) == "f,f"


def test_labels_count_and_order():
    assert len(eopra.LABELS) == 49
    assert eopra.LABELS[0] == "eq"
    assert eopra.LABELS[1:7] == tuple(f"f,{d}" for d in eopra.DISTANCES)
    assert eopra.LABELS[-1] == "rf,ft"
    assert all(eopra.label_index(name) == i for i, name in enumerate(eopra.LABELS))


@pytest.mark.parametrize("bad", ["x,y", "f", "f,vc,1", "", "F,VC", "eq,vc"])
def test_bad_labels_are_named(bad):
    with pytest.raises(QcbrError, match="unknown EOPRA_6 label"):
        eopra.parse_label(bad)


def test_relation_examples():
    assert eopra.relation((0, 0, 0), (1, 0, math.pi)) == "0_0"
    assert eopra.relation((0, 0, 0), (1, 0, 0)) == "0_12"
    assert eopra.relation((0, 0, 0), (0, 1, 0)) == "6_18"
    assert eopra.relation((0, 0, 0), (0, 0, math.pi / 2)) == "s_6"
    assert eopra.relation((0, 0, 0), (1, 1, 0), m=1) == "1_3"


def test_relation_names_and_count():
    names = eopra.relation_names()
    assert len(names) == eopra.relation_count() == 600
    assert len(set(names)) == 600


@settings(deadline=None)  # a loaded machine must not fail a correct test
@given(st.sampled_from(eopra.relation_names()))
def test_converse_is_an_involution(name):
    assert eopra.converse(eopra.converse(name)) == name


@settings(deadline=None)  # a loaded machine must not fail a correct test
@given(st.floats(-10, 10), st.floats(-10, 10), st.floats(-math.pi, math.pi),
       st.floats(-10, 10), st.floats(-10, 10), st.floats(-math.pi, math.pi))
def test_converse_of_relation_is_relation_reversed(ax, ay, at, bx, by, bt):
    a, b = (ax, ay, at), (bx, by, bt)
    assert eopra.converse(eopra.relation(a, b)) == eopra.relation(b, a)


def test_converse_of_same_position():
    assert eopra.converse("s_5") == "s_19"
    assert eopra.converse("s_0") == "s_0"
    assert eopra.converse("3_21") == "21_3"


@pytest.mark.parametrize("bad", ["24_0", "0_24", "s_24", "s_", "_1", "a_b", "1_2_3", "01_2", "-1_2"])
def test_bad_relations_are_named(bad):
    with pytest.raises(QcbrError, match="unknown OPRA_6 relation"):
        eopra.parse_relation(bad)


def test_bad_points():
    with pytest.raises(QcbrError, match="observer"):
        eopra.label((0.0, 0.0), (1.0, 1.0))
    with pytest.raises(QcbrError, match="target"):
        eopra.label((0.0, 0.0, 0.0), (float("nan"), 1.0))


def test_converse_holds_on_a_ray_s_tolerance_with_equal_coordinates():
    """Hypothesis's case: b straight behind a along equal y, a's heading exactly the tolerance off
    the ray; the bearing from b is the same either way it is computed (no signed zero tells them
    apart)."""
    a, b = (1.0, 1e-9, 1e-9), (0.0, 1e-9, 0.0)
    assert eopra.converse(eopra.relation(a, b)) == eopra.relation(b, a)
