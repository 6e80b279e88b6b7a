"""Bad input: each a clear error naming the file and the line (or node / net) and a non-zero exit."""

from __future__ import annotations

import subprocess
import sys

import pytest

from flow.bookshelf import read_design, read_placement
from flow.errors import BookshelfError
from tests.bookshelf.tinyfiles import NETS, NODES, PL, SCL, write_tiny


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "flow.cli", *args], capture_output=True, text=True)


CASES = {
    "missing file named in the .aux": (dict(scl=None), "tiny.aux", "tiny.scl"),
    "header count disagrees": (
        dict(nodes=NODES.replace("NumNodes : 6", "NumNodes : 7")),
        "tiny.nodes",
        "NumNodes says 7",
    ),
    "terminal count disagrees": (
        dict(nodes=NODES.replace("NumTerminals : 2", "NumTerminals : 3")),
        "tiny.nodes",
        "NumTerminals",
    ),
    "truncated nets": (dict(nets=NETS[: NETS.index("  p2 I")]), "tiny.nets:", "net 2"),
    "truncated pl": (dict(pl=PL[: PL.rindex("40")]), "tiny.pl:8", "got 'p2  100'"),
    "scl field without a value": (
        dict(scl=SCL.replace(" SubrowOrigin : 0 Numsites : 120\nEnd", "Numsites :\nEnd", 1)),
        "tiny.scl:3",
        "unexpected token 'Numsites'",
    ),
    "truncated scl": (dict(scl=SCL[: SCL.rindex("End")]), "tiny.scl", "truncated"),
    "unknown node in a net": (dict(nets=NETS.replace("  b O", "  zz O")), "tiny.nets:7", "unknown node 'zz'"),
    "non-numeric node size": (dict(nodes=NODES.replace("m2  16", "m2  1x6")), "tiny.nodes:8", "'1x6'"),
    "non-numeric pin offset": (dict(nets=NETS.replace("-3 4", "-3 four")), "tiny.nets:13", "'four'"),
    "non-numeric position": (dict(pl=PL.replace("80   24", "80   abc")), "tiny.pl:6", "'abc'"),
    "bad direction": (dict(nets=NETS.replace("a I :", "a Q :")), "tiny.nets:6", "node I|O|B"),
    "unknown node in pl": (dict(pl=PL.replace("p2  100", "p9  100")), "tiny.pl", "p9"),
    "NaN position": (dict(pl=PL.replace("80   24", "80   nan")), "tiny.pl:6", "non-finite"),
    "flag before a pl record": (dict(pl=PL.replace("a    10", "/FIXED a 10")), "tiny.pl:3", "got '/FIXED a 10"),
    "flag inside a pl position": (dict(pl=PL.replace("b    20", "b 20 /FIXED")), "tiny.pl:4", "got 'b 20 /FIXED"),
}


@pytest.mark.parametrize("kernels", [False, True], ids=["numpy", "kernels"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_names_file_and_line(case, kernels, tmp_path, monkeypatch):
    """The same errors whether the fast path's passes are numpy or the compiled kernels."""
    from flow.bookshelf import kernels as compiled
    from flow.bookshelf import scan

    if kernels and not compiled.available():
        pytest.skip("numba is not installed")
    monkeypatch.setattr(scan, "KERNELS_FROM", 0 if kernels else 1 << 62)
    override, where, what = CASES[case]
    aux = write_tiny(tmp_path, **override)
    with pytest.raises(BookshelfError) as err:
        read_design(aux)
    assert where in str(err.value) and what in str(err.value), str(err.value)


def test_cli_exit_code_and_message(tmp_path):
    aux = write_tiny(tmp_path, nets=NETS.replace("  b O", "  zz O"))
    res = cli("info", str(aux))
    assert res.returncode == 1
    assert "tiny.nets:7" in res.stderr and "unknown node 'zz'" in res.stderr
    assert "Traceback" not in res.stderr


def test_missing_aux(tmp_path):
    res = cli("info", str(tmp_path / "nope.aux"))
    assert res.returncode == 1 and "nope.aux" in res.stderr


def test_placement_missing_nodes(tmp_path):
    d = read_design(write_tiny(tmp_path))
    (tmp_path / "part.pl").write_text("UCLA pl 1.0\na 1 2 : N\n")
    with pytest.raises(BookshelfError, match="lists 1 of 6 nodes"):
        read_placement(tmp_path / "part.pl", d)
    assert read_placement(tmp_path / "part.pl", d, require_all=False).x[0] == 1


@pytest.mark.parametrize("ext", ["nodes", "nets", "pl"])
def test_corrupt_gzip_is_a_clear_error(ext, tmp_path):
    """A gzip file whose deflate stream is damaged (zlib.error, once a traceback): an error naming the file."""
    import gzip

    aux = write_tiny(tmp_path)
    path = aux.with_suffix(f".{ext}")
    data = bytearray(gzip.compress(path.read_bytes()))
    data[12:24] = b"x" * 12
    path.write_bytes(bytes(data))
    with pytest.raises(BookshelfError, match=rf"tiny\.{ext}: corrupt gzip"):
        read_design(aux)
