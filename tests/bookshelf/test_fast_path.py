"""The fast parser (flow.bookshelf.fast, on flow.bookshelf.scan) gives arrays bit-identical to the reference
parser (flow.bookshelf.reference); the dispatcher (flow.bookshelf.reader) falls back on Fallback alone."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from flow.bookshelf import fast, reader, reference, write_design
from flow.bookshelf.reader import read_design, read_nodes, read_pl, read_placement
from flow.bookshelf.scan import Fallback, NameTable, Tokens
from flow.generate import generate_design
from tests.bookshelf.tinyfiles import NETS, NODES, PL, write_tiny
from tests.conftest import BENCH, bench_aux

ARRAYS = (
    "node_names",
    "width",
    "height",
    "terminal",
    "terminal_ni",
    "net_names",
    "net_start",
    "pin_node",
    "pin_dx",
    "pin_dy",
    "pin_dir",
    "net_weight",
    "node_weight",
)


def identical(a, b) -> bool:
    """Same dtype, shape and bits (float64 compared as int64, so -0.0 != 0.0 and NaNs compare)."""
    if a is None or b is None:
        return a is None and b is None
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype != b.dtype or a.shape != b.shape:
        return False
    if a.dtype.kind == "f":
        return np.array_equal(a.view(np.int64), b.view(np.int64))
    return bool(np.array_equal(a, b))


def assert_identical(ref, fast):
    for f in ARRAYS:
        assert identical(getattr(ref, f), getattr(fast, f)), f
    for f in ("x", "y", "orient", "fixed_flag"):
        assert identical(getattr(ref.placement, f), getattr(fast.placement, f)), f
    for f in ("y", "height", "site_width", "site_spacing", "x0", "num_sites", "orient", "symmetry"):
        assert identical(getattr(ref.rows, f), getattr(fast.rows, f)), f


def read_both(aux, monkeypatch, **kw):
    monkeypatch.setattr(reader, "FAST", False)
    ref = read_design(aux, **kw)
    monkeypatch.setattr(reader, "FAST", True)
    return ref, read_design(aux, **kw)


def assert_fast_path_taken(aux):
    """Each file of the design goes through the fast parser (no Fallback)."""
    files = reader.read_aux(aux)
    names, *_, table = fast.read_nodes(files["nodes"])
    if files.get("nets") is not None:
        fast.read_nets(files["nets"], table)
    if files.get("pl") is not None:
        fast.read_pl(files["pl"])


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    d, _ = generate_design(cells=1500, macros=8, pads=30, seed=5, name="fastgen")
    return write_design(d, tmp_path_factory.mktemp("fastgen"))


@pytest.mark.parametrize("rel", ["iccad04/ibm01/ibm01.aux", "ispd02/ibm01/ibm01.aux"])
def test_ibm01_fast_equals_reference(rel, monkeypatch):
    aux = bench_aux(rel)
    assert_fast_path_taken(aux)
    assert_identical(*read_both(aux, monkeypatch))


def test_generated_fast_equals_reference(generated, monkeypatch):
    assert_fast_path_taken(generated)
    assert_identical(*read_both(generated, monkeypatch))


def test_ispd2005_partial_fast_equals_reference(monkeypatch):
    aux = bench_aux("ispd2005-partial/adaptec1/adaptec1.aux")
    assert_identical(*read_both(aux, monkeypatch, allow_missing=True))


def test_tiny_and_variants_fast_equals_reference(tmp_path, monkeypatch):
    for name, override in tiny_variants().items():
        aux = write_tiny(tmp_path / name.replace(" ", "_"), **override)
        assert_identical(*read_both(aux, monkeypatch))


def tiny_variants() -> dict[str, dict[str, str]]:
    """Tiny designs that take each branch of the fast path (or its Fallback)."""
    return {
        "plain": {},
        "crlf": {k: v.replace("\n", "\r\n") for k, v in dict(nodes=NODES, nets=NETS, pl=PL).items()},
        "non-ascii name": dict(
            nodes=NODES.replace(" a ", " \u00e4 "),
            nets=NETS.replace(" a I", " \u00e4 I"),
            pl=PL.replace("a ", "\u00e4 "),
        ),
        "pl out of order": dict(pl=PL.replace("a    10   12  : N\n", "") + "a 10 12 : N\n"),
        "long names": dict(
            nodes=NODES.replace(" m1 ", " macro_with_a_very_long_hierarchical_name/m1 "),
            nets=NETS.replace(" m1 ", " macro_with_a_very_long_hierarchical_name/m1 "),
            pl=PL.replace("m1 ", "macro_with_a_very_long_hierarchical_name/m1 "),
        ),
        "regular nets, N names": dict(  # every net named, every pin with offsets; names starting with N
            nodes=NODES.replace(" a ", " N1 ").replace(" b ", " NetDegreeX "),
            nets=NETS.replace(" a I", " N1 I").replace(" b O", " NetDegreeX O")
            .replace("NetDegree : 2\n", "NetDegree : 2 n1\n").replace("m1 O\n", "m1 O : 0 0\n")
            .replace("p1 I\n", "p1 I : 1 1\n").replace("p2 I\n", "p2 I : 0 -0\n"),
            pl=PL.replace("a ", "N1 ").replace("b ", "NetDegreeX "),
        ),
        "flag inside a pl line": dict(pl=PL.replace("24  : N /FIXED", "24 /FIXED : N")),
        "pl without orientations": dict(pl=PL.replace("  : N\n", "\n")),
        "exponent offsets": dict(nets=NETS.replace("-3 4", "-3e0 4E-1")),
    }


def test_mms_stray_last_line_fast(caplog):
    names, w, h, term, _ = read_nodes(bench_aux("mms-partial/adaptec1/adaptec1.nodes"))
    assert len(names) == 211447 and int(term.sum()) == 480
    assert "has no size" in caplog.text
    fast.read_nodes(bench_aux("mms-partial/adaptec1/adaptec1.nodes"))  # handled without a Fallback


FLOAT_WORDS = [
    "0", "-0", "+0", "1", "-671", "+5", "5.", ".5", "-.5", "0.1", "3.14159265358979", "-11.5",
    "1.77636e-15", "1E5", "123456789012345678", "9007199254740993", "0.30000000000000004",
    "12345678", "1234567.8", "99999999.5", "-0.000001", "4503599627370497.5", "1e-320", "2.5e+3",
    "0000000000000000001.5", "1_0", "-12345678901234567", "0.0000000000000000000001", "1." + "0" * 22,
]  # fmt: skip


def test_floats_identical_to_float():
    words = FLOAT_WORDS
    tok = Tokens(" ".join(words).encode())
    got = tok.floats(np.arange(len(words)))
    want = np.array([float(w) for w in words])
    assert got.view(np.int64).tolist() == want.view(np.int64).tolist()
    rng = np.random.default_rng(0)
    many = [f"{v:.{p}f}" for v, p in zip(rng.normal(0, 1e4, 5000), rng.integers(0, 12, 5000), strict=True)]
    tok = Tokens("\n".join(many).encode())
    assert tok.floats(np.arange(len(many))).tolist() == [float(w) for w in many]
    for bad in ("abc", "nan", "1x6", "-", "."):
        with pytest.raises(Fallback):
            Tokens(f"1 {bad} 2".encode()).floats(np.arange(3))


def test_name_table_lookup_exact():
    names = np.array(["a", "b", "o12", "p1234567", "p12345678", "p123456789", "x" * 40], dtype=object)
    table = NameTable.from_names(names)
    query = ["p123456789", "a", "zz", "x" * 40, "x" * 41, "p12345678", "p1234567", "o1", "o12"]
    tok = Tokens(" ".join(query).encode())
    assert table.lookup(tok, np.arange(len(query))).tolist() == [5, 0, -1, 6, -1, 4, 3, -1, 2]
    with pytest.raises(Fallback):
        NameTable.from_names(np.array(["a", "b", "a"], dtype=object))


def test_read_pl_fast_equals_reference(monkeypatch):
    path = bench_aux("iccad04/ibm01/ibm01.pl")
    fast = read_pl(path)
    monkeypatch.setattr(reader, "FAST", False)
    ref = read_pl(path)
    assert all(identical(a, b) for a, b in zip(ref, fast, strict=True))


def test_name_table_numbered_names():
    rng = np.random.default_rng(3)
    names = np.array([f"o{i}" for i in range(100)] + [f"p{i}" for i in range(1, 8)], dtype=object)
    names = names[rng.permutation(len(names))]
    table = NameTable.from_names(names)
    assert table.dense is not None  # a letter + a number: looked up by (letter, number)
    query = ["o0", "o01", "o99", "o100", "p5", "p0", "p8", "q1", "o5x", "o", "o123456789", "o00", "1", str(names[7])]
    tok = Tokens(" ".join(query).encode())
    where = {n: i for i, n in enumerate(names)}
    assert table.lookup(tok, np.arange(len(query))).tolist() == [where.get(q, -1) for q in query]
    with pytest.raises(Fallback):
        NameTable.from_names(np.array(["o1", "o2", "o1"], dtype=object))


def test_batched_and_chunked_fast_path(monkeypatch):
    """Small batches and tokenizing chunks (as on ISPD2005-scale files) give the same arrays."""
    from flow.bookshelf import scan

    aux = bench_aux("iccad04/ibm01/ibm01.aux")
    monkeypatch.setattr(scan, "_BATCH", 1000)
    monkeypatch.setattr(scan, "_CHUNK", 1 << 12)
    assert_fast_path_taken(aux)
    assert_identical(*read_both(aux, monkeypatch))


def test_page_size_for_restores_numpy_setting():
    from numpy._core import multiarray

    from flow.bookshelf import scan

    before = multiarray._set_madvise_hugepage(True)
    try:
        with scan.page_size_for(scan._SMALL_PAGES_FROM):
            assert multiarray._set_madvise_hugepage(False) is False  # off inside (and kept off)
        assert multiarray._set_madvise_hugepage(True) is True  # restored
        with scan.page_size_for(1000):
            assert multiarray._set_madvise_hugepage(True) is True  # small reads leave it alone
    finally:
        multiarray._set_madvise_hugepage(before)


@pytest.fixture
def kernels_on(monkeypatch):
    """Every file's passes through the compiled kernels (flow.bookshelf.kernels), however small."""
    from flow.bookshelf import kernels, scan

    if not kernels.available():
        pytest.skip("numba is not installed")
    monkeypatch.setattr(scan, "KERNELS_FROM", 0)


def test_kernels_fast_equals_reference(kernels_on, generated, tmp_path, monkeypatch):
    for rel in ("iccad04/ibm01/ibm01.aux", "ispd02/ibm01/ibm01.aux"):
        assert_fast_path_taken(bench_aux(rel))
        assert_identical(*read_both(bench_aux(rel), monkeypatch))
    assert_fast_path_taken(generated)
    assert_identical(*read_both(generated, monkeypatch))
    aux = bench_aux("ispd2005-partial/adaptec1/adaptec1.aux")
    assert_identical(*read_both(aux, monkeypatch, allow_missing=True))
    for name, override in tiny_variants().items():
        aux = write_tiny(tmp_path / name.replace(" ", "_"), **override)
        assert_identical(*read_both(aux, monkeypatch))


def test_kernels_tokenize_marks(kernels_on):
    tok = Tokens.read(bench_aux("iccad04/ibm01/ibm01.nets"), ("NetDegree",))
    assert tok.jit is not None and len(tok.find("NetDegree")) == 14111


def test_kernels_from_the_design_size():
    from flow.bookshelf import kernels, scan

    path = bench_aux("iccad04/ibm01/ibm01.nodes")
    assert Tokens.read(path).jit is None  # a small file, read alone: the numpy passes
    with scan.design_bytes(scan.KERNELS_FROM):
        assert (Tokens.read(path).jit is not None) == kernels.available()  # in a large design
    assert Tokens.read(path).jit is None


def test_kernel_floats_identical_to_float(kernels_on):
    from flow.bookshelf import kernels

    words = FLOAT_WORDS + ["abc", "-", ".", "1x6", "--1", "+.", "1.2.3"]
    tok = Tokens(" ".join(words).encode())
    out = np.empty(len(words))
    kernels.floats(tok.buf, tok.start.copy(), tok.length.copy(), out)
    for w, v in zip(words, out.tolist(), strict=True):  # exact where parsed, NaN (declined) elsewhere
        assert np.isnan(v) or np.float64(v).view(np.int64) == np.float64(float(w)).view(np.int64), w
    assert np.isnan(out[len(FLOAT_WORDS) :]).all()
    got = Tokens(" ".join(FLOAT_WORDS).encode()).floats(np.arange(len(FLOAT_WORDS)))
    assert got.view(np.int64).tolist() == np.array([float(w) for w in FLOAT_WORDS]).view(np.int64).tolist()
    for bad in ("abc", "nan", "1x6", "-", "."):
        with pytest.raises(Fallback):
            Tokens(f"1 {bad} 2".encode()).floats(np.arange(3))


def test_kernel_name_tables(kernels_on):
    test_name_table_lookup_exact()
    test_name_table_numbered_names()


# ----- the dispatcher: Fallback alone makes a file go to the reference parser --------------------


def test_dispatcher_falls_back_on_fallback_and_says_so(tmp_path, monkeypatch, caplog):
    """A file the fast parser declines (a non-ASCII name) is read by the reference parser, with a
    debug line naming the file and the reason; the design is the reference parser's."""
    aux = write_tiny(tmp_path, **tiny_variants()["non-ascii name"])
    with pytest.raises(Fallback, match="non-ASCII"):
        fast.read_nodes(aux.with_suffix(".nodes"))
    with caplog.at_level(logging.DEBUG, logger="flow.bookshelf.reader"):
        ref, got = read_both(aux, monkeypatch)
    assert_identical(ref, got)
    assert got.node_names[0] == "\u00e4"
    lines = [r.getMessage() for r in caplog.records if r.name == "flow.bookshelf.reader"]
    for ext in ("nodes", "nets", "pl"):
        assert any(f"tiny.{ext}: the fast Bookshelf parser declines" in m for m in lines), (ext, lines)
    assert any("tiny.nodes" in m and "non-ASCII" in m for m in lines), lines


def test_dispatcher_is_quiet_when_the_fast_parser_reads_everything(caplog):
    with caplog.at_level(logging.DEBUG, logger="flow.bookshelf.reader"):
        read_design(bench_aux("iccad04/ibm01/ibm01.aux"))
    assert not [r for r in caplog.records if r.name == "flow.bookshelf.reader"]


def test_an_error_in_the_fast_parser_is_not_swallowed(tmp_path):
    """Any exception but Fallback from the fast parser surfaces: the reference parser never runs.
    The crafted input (a path of None, which the fast parser does not expect) raises TypeError,
    one of the exceptions the old catch-list turned into a silent reference read."""
    called = []

    def reference_read():
        called.append(True)
        return "reference"

    with pytest.raises(TypeError):
        reader.either(tmp_path / "x.nodes", lambda: fast.read_nodes(None), reference_read)
    with pytest.raises(AttributeError):  # a .nets read without its name table
        aux = write_tiny(tmp_path)
        reader.either(aux, lambda: fast.read_nets(aux.with_suffix(".nets"), None), reference_read)
    assert not called

    def declines():
        raise Fallback("declined")

    assert reader.either(tmp_path, declines, reference_read) == "reference" and called == [True]


def test_every_parser_identical_on_the_shared_case(monkeypatch):
    """The macros-only .pl of ../shared/cases (178 of ibm06's macros): fast and reference parsers agree
    on its records and on its placement mapped onto ibm06 (require_all=False)."""
    case = BENCH.parent / "cases" / "ibm06-dreamplace-early-stop.pl"
    if not case.exists():
        pytest.skip(f"{case} not available")
    design = read_design(bench_aux("iccad04/ibm06/ibm06.aux"))
    for check in (True, False):
        got, want = fast.read_pl(case, check), reference.read_pl(case, check)
        assert len(got[0]) == 178 and all(identical(a, b) for a, b in zip(want, got, strict=True))
    table = NameTable.from_names(design.node_names)
    got = fast.read_placement(case, design, table, require_all=False)
    want = reference.read_placement(case, design, require_all=False)
    for f in ("x", "y", "orient", "fixed_flag"):
        assert identical(getattr(want, f), getattr(got, f)), f
    assert identical(read_placement(case, design, require_all=False).x, want.x)


def test_flags_before_a_record_fall_back_and_name_the_line(tmp_path, monkeypatch):
    """A /FIXED or ':' before a line's name and position (once an IndexError or a flag on the last
    node in both parsers): the fast parser declines, the reference parser names the line."""
    from flow.errors import BookshelfError

    for i, pl in enumerate(("UCLA pl 1.0\n/FIXED\n", PL.replace("a    10   12  : N", "/FIXED a 10 12 : N"),
                            PL.replace("b    20   12  : FS", "b 20 /FIXED 12 : FS"), "UCLA pl 1.0\n: N a 1 2\n")):
        aux = write_tiny(tmp_path / str(i), pl=pl)
        with pytest.raises(Fallback):
            fast.read_pl(aux.with_suffix(".pl"))
        with pytest.raises(BookshelfError, match=r"tiny\.pl:\d+: expected 'name x y"):
            read_design(aux)
