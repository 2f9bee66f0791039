"""EOPRA_m qualitative relations: directions (OPRA_m sectors), regions, elevated-point distances.

An *oriented point* is ``(x, y, theta)``; a plain point is ``(x, y)``. Angles are radians,
counter-clockwise positive, so positive bearings are to the left of the heading (docs/method.md §1).

- A *sector* of OPRA_m is one of ``4m`` numbers counted counter-clockwise from the heading: even
  sector ``2k`` is the ray at exactly ``k * pi / (2m)``, odd sector ``2k+1`` the open wedge after it.
- A *region* (EOPRA_6 only) groups three consecutive sectors: ``f`` is 23, 0, 1; ``lf`` 2, 3, 4; ...
- A *distance class* comes from elevated points with granularity ``n = 6`` and elevation ``delta``:
  ``vc`` <= delta/3 < ``c`` <= 2delta/3 < ``m`` <= delta < ``f`` <= 1.5delta < ``vf`` <= 3delta < ``ft``.
- A *label* is ``"region,distance"`` or ``"eq"`` for the reference itself: 49 labels in all, with the
  index order of :data:`LABELS` (``eq`` first, then region-major).
- A full OPRA_m *relation* is ``"i_j"`` (B in sector i of A, A in sector j of B) or ``"s_k"`` (same
  position, B's heading in sector k of A's).
"""

from __future__ import annotations

import math
from typing import Sequence

from qcbr.errors import QcbrError

M = 6
TOLERANCE_RAD = 1e-9
DELTA_M = 1.0

REGIONS: tuple[str, ...] = ("f", "lf", "l", "lb", "b", "rb", "r", "rf")
DISTANCES: tuple[str, ...] = ("vc", "c", "m", "f", "vf", "ft")
EQ = "eq"
LABELS: tuple[str, ...] = (EQ,) + tuple(f"{r},{d}" for r in REGIONS for d in DISTANCES)
LABEL_INDEX: dict[str, int] = {name: i for i, name in enumerate(LABELS)}

# Ratios of the elevated-point ring boundaries to delta for n = 6: ep * delta / n for even ep <= n,
# n * delta / (2n - ep) beyond (docs/method.md §1).
_N = 6
DISTANCE_BOUNDARY_RATIOS: tuple[float, ...] = tuple(
    ep / _N if ep <= _N else _N / (2 * _N - ep) for ep in range(2, 2 * _N, 2)
)


def normalize_angle(a: float) -> float:
    """The angle in [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def sector(bearing_rad: float, m: int = M, tol: float = TOLERANCE_RAD) -> int:
    """The OPRA_m sector (0 .. 4m-1) of a bearing relative to a heading.

    A bearing within ``tol`` of a ray ``k * pi / m`` belongs to the ray (sector ``2k``).
    """
    if m < 1:
        raise QcbrError(f"granularity m must be a positive integer, got {m}")
    step = math.pi / m
    # the offset from the nearest ray, taken before wrapping: exact (IEEE remainder), so a bearing
    # tol below a ray is on it as one tol above is (wrapping -tol first rounds it to just over tol)
    off = math.remainder(bearing_rad, step)
    ray = round((bearing_rad - off) / step)
    if abs(off) <= tol:
        return (2 * ray) % (4 * m)
    return (2 * ray + (1 if off > 0 else -1)) % (4 * m)


def region_of_sector(s: int) -> str:
    """The EOPRA_6 region of an OPRA_6 sector."""
    if not 0 <= s < 4 * M:
        raise QcbrError(f"OPRA_6 sector must be in 0..{4 * M - 1}, got {s}")
    return REGIONS[((s + 1) % (4 * M)) // 3]


def distance_class(distance_m: float, delta_m: float = DELTA_M) -> str:
    """The elevated-point distance class of a distance; a boundary belongs to the nearer class."""
    if not distance_m >= 0.0:  # also rejects NaN
        raise QcbrError(f"distance must be a non-negative number, got {distance_m}")
    if not delta_m > 0.0:
        raise QcbrError(f"elevation delta must be positive, got {delta_m}")
    for name, ratio in zip(DISTANCES, DISTANCE_BOUNDARY_RATIOS):
        if distance_m <= ratio * delta_m:
            return name
    return DISTANCES[-1]


def distance_bounds(name: str, delta_m: float = DELTA_M) -> tuple[float, float]:
    """The (exclusive lower, inclusive upper) bound in metres of a distance class; ``ft`` is open."""
    i = _index(DISTANCES, name, "distance class")
    lo = 0.0 if i == 0 else DISTANCE_BOUNDARY_RATIOS[i - 1] * delta_m
    hi = DISTANCE_BOUNDARY_RATIOS[i] * delta_m if i < len(DISTANCE_BOUNDARY_RATIOS) else math.inf
    return lo, hi


#: The distance, as a multiple of δ, that stands for each class wherever a label must become a
#: point: the middle of the class; ``ft``, which is open, half a δ past its bound (the camera
#: sees no farther than 3 m, so a farther place is only ever "a little beyond sight").
REPRESENTATIVE_DISTANCE: dict[str, float] = {"vc": 1 / 6, "c": 0.5, "m": 5 / 6, "f": 1.25, "vf": 2.25, "ft": 3.5}


def representative_polar(label: str, delta_m: float = DELTA_M) -> tuple[float, float]:
    """``(bearing_rad, distance_m)`` standing for a label: its region's centre direction (a
    multiple of 45°) at its class's :data:`REPRESENTATIVE_DISTANCE`; ``(0, 0)`` for ``eq``."""
    parts = parse_label(label)
    if parts is None:
        return 0.0, 0.0
    region, distance = parts
    return REGIONS.index(region) * math.pi / 4, REPRESENTATIVE_DISTANCE[distance] * delta_m


def label_point(label: str, delta_m: float = DELTA_M) -> tuple[float, float]:
    """The point, in the observer's frame, that stands for a label (:func:`representative_polar`)."""
    bearing, distance = representative_polar(label, delta_m)
    return distance * math.cos(bearing), distance * math.sin(bearing)


def label_of(region: str, distance: str) -> str:
    """Format a label from a region and a distance class, checking both."""
    _index(REGIONS, region, "region")
    _index(DISTANCES, distance, "distance class")
    return f"{region},{distance}"


def parse_label(label: str) -> tuple[str, str] | None:
    """``(region, distance)`` of a label, or ``None`` for ``eq``; a bad label raises QcbrError."""
    if label == EQ:
        return None
    if label not in LABEL_INDEX:
        raise QcbrError(
            f"unknown EOPRA_6 label {label!r}: expected 'eq' or 'REGION,DISTANCE' with REGION in "
            f"{'|'.join(REGIONS)} and DISTANCE in {'|'.join(DISTANCES)}"
        )
    region, distance = label.split(",")
    return region, distance


def label_index(label: str) -> int:
    """The index of a label in :data:`LABELS` (the row of the CND matrix)."""
    parse_label(label)
    return LABEL_INDEX[label]


def label(
    observer: Sequence[float],
    target: Sequence[float],
    delta_m: float = DELTA_M,
    tol: float = TOLERANCE_RAD,
) -> str:
    """The EOPRA_6 label of ``target`` (x, y) seen from the oriented point ``observer`` (x, y, theta).

    ``eq`` when the two points coincide (within ``tol`` metres).
    """
    ox, oy, otheta = _oriented(observer, "observer")
    tx, ty = _point(target, "target")
    dx, dy = tx - ox, ty - oy
    d = math.hypot(dx, dy)
    if d <= tol:
        return EQ
    s = sector(math.atan2(dy, dx) - otheta, M, tol)
    return f"{region_of_sector(s)},{distance_class(d, delta_m)}"


def relation(
    a: Sequence[float], b: Sequence[float], m: int = M, tol: float = TOLERANCE_RAD
) -> str:
    """The OPRA_m base relation from oriented point ``a`` to oriented point ``b``: ``i_j`` or ``s_k``."""
    ax, ay, at = _oriented(a, "a")
    bx, by, bt = _oriented(b, "b")
    dx, dy = bx - ax, by - ay
    if math.hypot(dx, dy) <= tol:
        return f"s_{sector(bt - at, m, tol)}"
    i = sector(math.atan2(dy, dx) - at, m, tol)
    # ay - by, not -dy: equal coordinates give +0.0 both ways, so the bearing from b is computed as
    # relation(b, a) computes it (atan2(-0.0, x) is -pi where atan2(0.0, x) is pi, and a bearing
    # tol from a ray would fall on either side), and the converse of a relation is exactly the
    # relation reversed
    j = sector(math.atan2(ay - by, ax - bx) - bt, m, tol)
    return f"{i}_{j}"


def parse_relation(name: str, m: int = M) -> tuple[str, int, int]:
    """``("ij", i, j)`` or ``("s", k, 0)`` for an OPRA_m relation name; bad names raise QcbrError."""
    n = 4 * m
    head, sep, tail = name.partition("_")
    try:
        if sep and head == "s":
            k = int(tail)
            if 0 <= k < n and tail == str(k):
                return "s", k, 0
        elif sep:
            i, j = int(head), int(tail)
            if 0 <= i < n and 0 <= j < n and head == str(i) and tail == str(j):
                return "ij", i, j
    except ValueError:
        pass
    raise QcbrError(
        f"unknown OPRA_{m} relation {name!r}: expected 'i_j' or 's_k' with i, j, k in 0..{n - 1}"
    )


def converse(name: str, m: int = M) -> str:
    """The converse relation: ``i_j`` -> ``j_i``, ``s_k`` -> ``s_(4m-k mod 4m)``."""
    kind, i, j = parse_relation(name, m)
    if kind == "s":
        return f"s_{(-i) % (4 * m)}"
    return f"{j}_{i}"


def relation_count(m: int = M) -> int:
    """How many OPRA_m base relations there are: (4m)^2 + 4m."""
    return (4 * m) ** 2 + 4 * m


def relation_names(m: int = M) -> tuple[str, ...]:
    """Every OPRA_m base relation, ``i_j`` row-major first, then ``s_0 .. s_(4m-1)``."""
    n = 4 * m
    return tuple(f"{i}_{j}" for i in range(n) for j in range(n)) + tuple(f"s_{k}" for k in range(n))


def _index(names: tuple[str, ...], name: str, what: str) -> int:
    try:
        return names.index(name)
    except ValueError:
        raise QcbrError(f"unknown {what} {name!r}: expected one of {'|'.join(names)}") from None


def _point(p: Sequence[float], what: str) -> tuple[float, float]:
    if len(p) < 2 or not all(math.isfinite(float(v)) for v in p[:2]):
        raise QcbrError(f"{what} must be finite x,y, got {tuple(p)!r}")
    return float(p[0]), float(p[1])


def _oriented(p: Sequence[float], what: str) -> tuple[float, float, float]:
    if len(p) != 3 or not all(math.isfinite(float(v)) for v in p):
        raise QcbrError(f"{what} must be a finite oriented point x,y,theta, got {tuple(p)!r}")
    return float(p[0]), float(p[1]), float(p[2])
