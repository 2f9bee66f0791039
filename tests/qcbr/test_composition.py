"""OPRA_m composition: published anchors, exact equality with an independent oracle, algebraic laws,
soundness on random configurations, the table cache, the GQR export and the ``qcbr compose`` CLI."""

from __future__ import annotations

import json
import math
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from oracle import Oracle

from qcbr import eopra
from qcbr.cli import main
from qcbr.composition import compose, compose_reference
from qcbr.composition_table import (
    FORMAT_VERSION,
    CompositionTable,
    build_bits,
    cache_path,
)
from qcbr.errors import QcbrError

PUBLISHED = Path(__file__).parent / "data" / "gqr_opra_published.comp"


@lru_cache(maxsize=None)
def table(m: int) -> CompositionTable:
    return CompositionTable.build(m)


def unpack(bits: np.ndarray, m: int) -> np.ndarray:
    return np.unpackbits(bits.view(np.uint8), axis=-1, bitorder="little")[..., : eopra.relation_count(m)].astype(bool)


# --- the anchors of docs/method.md §3 -------------------------------------------------------------------

@pytest.mark.parametrize(
    ("m", "r1", "r2", "expected"),
    [
        (1, "0_0", "0_0", {"0_2", "2_0", "s_0"}),
        (1, "1_0", "0_0", {"1_2", "3_0", "s_1"}),
        (2, "s_1", "s_1", {"s_1", "s_2", "s_3"}),
        (2, "1_7", "s_1", {"1_5", "1_6", "1_7"}),
        (6, "0_12", "0_12", {"0_12"}),
    ],
)
def test_published_anchor_sets(m, r1, r2, expected):
    assert compose(r1, r2, m) == expected
    assert table(m).compose(r1, r2) == expected


@pytest.mark.parametrize(("m", "r1", "r2", "size"), [(1, "1_3", "3_1", 17), (4, "3_5", "5_3", 91), (6, "1_1", "1_1", 139)])
def test_published_anchor_sizes(m, r1, r2, size):
    assert len(compose(r1, r2, m)) == size
    assert len(table(m).compose(r1, r2)) == size


def test_published_gqr_entries():
    """Entries copied from the OPRA_1/OPRA_2 tables that ship with GQR (source in the fixture)."""
    m, checked = None, 0
    for line in PUBLISHED.read_text().splitlines():
        if line.startswith("#"):
            continue
        if line.startswith("m = "):
            m = int(line[4:])
            continue
        pair, members = line.split("::")
        r1, r2 = (x.strip() for x in pair.split(":"))
        assert table(m).compose(r1, r2) == set(members.strip(" ()").split()), line
        checked += 1
    assert checked == 28


# --- exactness against the independent oracle ----------------------------------------------------

@pytest.mark.parametrize("m", [1, 2, 4])
def test_table_equals_oracle(m):
    oracle = Oracle(m).table()
    ours = unpack(table(m).bits, m)
    wrong = np.argwhere(oracle != ours)
    names = eopra.relation_names(m)
    assert len(wrong) == 0, [(names[a], names[b], names[c], bool(oracle[a, b, c])) for a, b, c in wrong[:5]]


@pytest.mark.parametrize("m", [1, 2])
def test_oracle_lattice_is_fine_enough(m):
    """Doubling the angle lattice finds no further configuration."""
    assert np.array_equal(Oracle(m, refinement=8).table(), Oracle(m, refinement=16).table())


def test_m6_sample_equals_oracle():
    m = 6
    oracle = Oracle(m)
    bits = table(m).bits
    rng = np.random.default_rng(20170735)
    count = eopra.relation_count(m)
    pairs = rng.integers(0, count, size=(2000, 2))
    # make sure every kind of pair is in the sample, same positions included
    pairs[:40, 0] = rng.integers(576, count, size=40)
    pairs[40:80, 1] = rng.integers(576, count, size=40)
    names = eopra.relation_names(m)
    for a, b in pairs.tolist():
        ours = frozenset(np.flatnonzero(unpack(bits[a, b], m)).tolist())
        assert ours == oracle.entry(a, b), (names[a], names[b])


# --- the three implementations agree ---------------------------------------------------------------

def test_compose_equals_table_m2_everywhere():
    names = eopra.relation_names(2)
    tab = table(2)
    for a in names:
        for b in names:
            assert compose(a, b, 2) == tab.compose(a, b)


def test_reference_equals_compose():
    rng = np.random.default_rng(7)
    for m, count in ((1, None), (2, 300), (6, 12)):
        names = eopra.relation_names(m)
        pairs = [(a, b) for a in names for b in names] if count is None else [
            (names[a], names[b]) for a, b in rng.integers(0, len(names), size=(count, 2))
        ]
        for a, b in pairs:
            assert compose_reference(a, b, m) == compose(a, b, m), (m, a, b)


# --- algebraic laws -------------------------------------------------------------------------------

@pytest.mark.parametrize("m", [1, 2, 4, 6])
def test_converse_law_on_every_entry(m):
    """(r1 ∘ r2)˘ = r2˘ ∘ r1˘ for every pair, on the packed table."""
    names = eopra.relation_names(m)
    conv = np.array([names.index(eopra.converse(x, m)) for x in names])
    tab = table(m)
    for a in range(len(names)):
        row = unpack(tab.bits[a], m)  # [b, r3]
        flipped = unpack(tab.bits[conv, conv[a]], m)  # [b, r3] = conv(b) ∘ conv(a)
        assert np.array_equal(row[:, conv], flipped), names[a]


@pytest.mark.parametrize("m", [1, 2, 6])
def test_identity_is_s0(m):
    tab = table(m)
    for r in eopra.relation_names(m):
        assert tab.compose("s_0", r) == {r}
        assert tab.compose(r, "s_0") == {r}


def test_every_entry_is_non_empty():
    for m in (1, 2, 4, 6):
        assert table(m).bits.any(axis=-1).all()


# --- soundness on random oriented points -----------------------------------------------------------

lattice_heading = st.integers(0, 47).map(lambda k: k * math.pi / 24)  # rays of OPRA_1..6 included
# Off the rays, a heading keeps clear of the tolerance band around them (multiples of pi / 12 for
# m = 1, 2, 4, 6): a point within the tolerance of a ray is on it for one observer and, after one
# rounding, just off it for another, and composition assumes exact relations.
any_heading = st.floats(-math.pi, math.pi, allow_nan=False).filter(
    lambda h: abs(math.remainder(h, math.pi / 12)) > 1e-6)
grid = st.integers(-3, 3).map(float)  # small grid: collinear and coincident triples are frequent
oriented = st.tuples(grid, grid, st.one_of(lattice_heading, any_heading))


@settings(max_examples=600, deadline=None)
@given(a=oriented, b=oriented, c=oriented, m=st.sampled_from([1, 2, 4, 6]))
@example(a=(0.0, 0.0, 0.0), b=(0.0, 0.0, 1e-9), c=(0.0, 0.0, 0.0), m=1)  # headings a tolerance apart, both ways
def test_composition_is_sound(a, b, c, m):
    ab, bc, ac = eopra.relation(a, b, m), eopra.relation(b, c, m), eopra.relation(a, c, m)
    assert ac in table(m).compose(ab, bc)


def test_composition_is_sound_on_uniform_points():
    rng = np.random.default_rng(3)
    for m in (1, 2, 4, 6):
        tab = table(m)
        for a, b, c in rng.uniform(-4, 4, size=(400, 3, 3)):
            assert eopra.relation(a, c, m) in tab.compose(eopra.relation(a, b, m), eopra.relation(b, c, m))


# --- the disk cache ---------------------------------------------------------------------------------

def test_cache_is_written_then_trusted(tmp_path):
    first = CompositionTable.load_or_build(2, tmp_path)
    path = cache_path(2, tmp_path)
    assert path.name == f"opra2-composition-v{FORMAT_VERSION}.bin" and path.exists()
    stamp = path.stat().st_mtime_ns
    second = CompositionTable.load_or_build(2, tmp_path)
    assert np.array_equal(first.bits, second.bits) and path.stat().st_mtime_ns == stamp
    assert not list(tmp_path.glob("*.tmp"))


@pytest.mark.parametrize("damage", ["flip", "truncate", "header", "stale", "other_m"])
def test_corrupt_or_stale_cache_is_rebuilt(tmp_path, damage):
    CompositionTable.load_or_build(2, tmp_path)
    path = cache_path(2, tmp_path)
    data = bytearray(path.read_bytes())
    head, _, payload = bytes(data).partition(b"\n")
    header = json.loads(head)
    if damage == "flip":
        data[-100] ^= 0x10
    elif damage == "truncate":
        data = data[:-8]
    elif damage == "header":
        data = bytearray(b"not json\n" + payload)
    else:
        header["version" if damage == "stale" else "m"] = 999
        data = bytearray(json.dumps(header).encode() + b"\n" + payload)
    path.write_bytes(bytes(data))
    rebuilt = CompositionTable.load_or_build(2, tmp_path)
    assert np.array_equal(rebuilt.bits, build_bits(2))
    assert path.read_bytes().partition(b"\n")[2] == build_bits(2).tobytes()


def test_cache_folder_from_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("QCBR_CACHE_DIR", str(tmp_path / "here"))
    assert cache_path(1).parent == tmp_path / "here"
    monkeypatch.delenv("QCBR_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_path(1).parent == tmp_path / "xdg" / "qcbr"


# --- GQR export -------------------------------------------------------------------------------------

def test_gqr_export_round_trips():
    tab = table(2)
    lines = tab.gqr_comp().splitlines()
    assert len(lines) == len(tab.names) ** 2
    for line in lines[::37]:
        pair, members = line.split(" :: ")
        r1, r2 = pair.split(" : ")
        assert members.startswith("(") and members.endswith(" )")
        assert set(members[1:-2].split()) == tab.compose(r1, r2)
    conv = dict(line.split(" :: ") for line in tab.gqr_conv().splitlines())
    assert conv["1_7"] == "7_1" and conv["s_3"] == "s_5" and len(conv) == len(tab.names)


# --- errors -----------------------------------------------------------------------------------------

@pytest.mark.parametrize(("r1", "r2"), [("1_x", "0_0"), ("0_0", "s_24"), ("24_0", "0_0"), ("01_1", "0_0")])
def test_bad_relation_names_raise_one_clear_error(r1, r2):
    with pytest.raises(QcbrError, match="unknown OPRA_6 relation"):
        compose(r1, r2)
    with pytest.raises(QcbrError, match="unknown OPRA_6 relation"):
        table(6).compose(r1, r2)


# --- the CLI ---------------------------------------------------------------------------------------

def test_cli_compose_json(capsys):
    assert main(["compose", "0_0", "0_0", "--m", "1", "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == ["0_2", "2_0", "s_0"]
    assert main(["compose", "1_1", "1_1", "--json"]) == 0
    assert len(json.loads(capsys.readouterr().out)) == 139


def test_cli_compose_table(tmp_path, capsys):
    out, conv = tmp_path / "opra1.comp", tmp_path / "opra1.conv"
    code = main(["compose", "--table", "--m", "1", "--out", str(out), "--conv", str(conv),
                 "--cache-dir", str(tmp_path / "cache"), "--json"])
    assert code == 0
    assert json.loads(capsys.readouterr().out)["entries"] == 400
    assert out.read_text() == table(1).gqr_comp() and conv.read_text() == table(1).gqr_conv()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["compose", "0_0"], "give two relations"),
        (["compose", "0_0", "9_9", "--m", "1"], "unknown OPRA_1 relation '9_9'"),
        (["compose", "0_0", "0_0", "--m", "0"], "--m must be a positive integer"),
        (["compose", "--table", "--m", "1"], "--table needs --out"),
        (["compose", "0_0", "0_0", "--m", "33"], "granularity m must be an integer in 1..32"),
        (["compose", "--table", "--m", "9", "--out", "{tmp}/t.comp"], "needs m in 1..8"),
    ],
)
def test_cli_errors_are_one_line_exit_2(argv, message, capsys, tmp_path):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv] + ["--cache-dir", str(tmp_path)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


@pytest.mark.slow
def test_whole_m6_table_equals_oracle():
    """All 360,000 entries at m = 6, one block of rows at a time."""
    m = 6
    oracle = Oracle(m)
    bits = table(m).bits
    n = 4 * m
    for first in range(n + 1):
        ours = unpack(bits[first * n:(first + 1) * n], m)
        assert np.array_equal(oracle.rows(first), ours), f"rows {first * n}..{first * n + n - 1}"
