"""Work done once (issue 22, item 9): `flow run` reads a design's files once (the ISPD2005 check's read is
the runner's), a cached MMS conversion is checked without reading its sources again (their sha256 kept
with their size and mtime), and `flow fetch` inflates an archive once. Files opened are counted with an
audit hook (Python's "open" event), not by replacing any project code."""

from __future__ import annotations

import gzip
import io
import os
import shutil
import sys
import tarfile
from collections import Counter
from contextlib import contextmanager
from pathlib import Path

import pytest

from flow.bookshelf import read_design
from flow.errors import FlowError
from flow.ispd2005.select import placed_form
from flow.ispd2005.unpack import safe_unpack
from flow.stages import manifest
from tests.bookshelf.test_fast_path import assert_identical
from tests.conftest import BENCH, bench_aux
from tests.ispd2005.original import write_original

_OPENED: list[Counter] = []  # the counters of the `opened()` blocks running


def _audit(event: str, args: tuple) -> None:
    if event == "open" and _OPENED and isinstance(args[0], str | bytes | os.PathLike):
        _OPENED[-1][os.path.abspath(os.fsdecode(args[0]))] += 1


sys.addaudithook(_audit)  # a hook stays for the process; it counts only inside opened()


@contextmanager
def opened():
    """Within: a Counter of the files opened, by absolute path."""
    seen: Counter = Counter()
    _OPENED.append(seen)
    try:
        yield seen
    finally:
        _OPENED.remove(seen)


def test_flow_run_reads_each_file_once(tmp_path):
    """placed_design's ISPD2005 check reads the .nodes, .scl and .pl, the runner's design gets only the
    netlist on top: every file of ibm01 is opened once, and the design is read_design's."""
    from flow.commands.run import placed_design
    from flow.stages import runner

    aux = bench_aux("iccad04/ibm01/ibm01.aux")
    kw = {"benchmarks": str(BENCH), "out": str(tmp_path / "runs"), "as_given": False, "mms_dir": None,
          "jobs": 1, "scheduler": None}
    try:
        with opened() as seen:
            assert placed_design("ibm01", kw, ["random"]) == "ibm01"
            design = runner.load_cached("ibm01", str(BENCH))
        assert_identical(read_design(aux), design)
        assert design.source == read_design(aux).source
    finally:
        runner._DESIGNS.pop(("ibm01", str(BENCH)), None)
    assert [seen[str(aux.with_suffix(f".{ext}"))] for ext in ("nodes", "nets", "wts", "pl", "scl")] == [1] * 5


def test_grid_runs_leave_the_netlist_to_the_workers(tmp_path):
    """With --jobs > 1 the seeds run in other processes: the check reads no netlist here."""
    from flow.commands.run import placed_design

    kw = {"benchmarks": str(BENCH), "out": str(tmp_path / "runs"), "as_given": False, "mms_dir": None,
          "jobs": 2, "scheduler": None}
    aux = bench_aux("iccad04/ibm01/ibm01.aux")
    with opened() as seen:
        placed_design("ibm01", kw, ["random"])
    assert seen[str(aux.with_suffix(".nets"))] == 0 and seen[str(aux.with_suffix(".nodes"))] == 1


@pytest.fixture
def original(tmp_path_factory) -> Path:
    return write_original(tmp_path_factory.mktemp("orig"))


def test_a_cached_conversion_reads_no_source_again(original, tmp_path):
    runs = tmp_path / "runs"
    nets, nodes = str(original.with_suffix(".nets")), str(original.with_suffix(".nodes"))
    with opened() as seen:
        assert placed_form(original, runs).form == "mms-converted"
    assert seen[nets] == 2 and seen[nodes] == 2  # each read once, hashed once
    manifest._HASH_CACHE.clear()  # as in a new `flow run` process
    with opened() as seen:
        assert placed_form(original, runs).form == "mms-cached"
    assert seen[nets] == 0 and seen[nodes] == 1, seen  # the check's geometry read alone: no hash
    st = Path(nets).stat()
    os.utime(nets, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))  # touched, same bytes
    manifest._HASH_CACHE.clear()
    with opened() as seen:
        assert placed_form(original, runs).form == "mms-cached"
    assert seen[nets] == 1  # hashed again: the same sha256, and the record takes the new mtime
    manifest._HASH_CACHE.clear()
    with opened() as seen:
        assert placed_form(original, runs).form == "mms-cached"
    assert seen[nets] == 0
    nets = Path(nets)
    nets.write_bytes(nets.read_bytes() + b"\n")  # other bytes
    assert placed_form(original, runs).form == "mms-converted"


def _archive(path: Path, files: dict[str, bytes]) -> Path:
    with tarfile.open(path, "w:gz") as tf:
        for name, data in files.items():
            info = tarfile.TarInfo(name)
            info.size = len(data)
            tf.addfile(info, io.BytesIO(data))
    return path


def test_fetch_inflates_an_archive_once(tmp_path):
    archive = _archive(tmp_path / "d.tar.gz", {"d/a.txt": b"a" * 5000, "d/b.txt": b"b" * 7000})
    dest = tmp_path / "dest"
    dest.mkdir()
    with opened() as seen:
        written = safe_unpack(archive, dest)
    assert seen[str(archive)] == 1, seen
    assert sorted(p.name for p in written) == ["a.txt", "b.txt"] and (dest / "d" / "b.txt").read_bytes() == b"b" * 7000


def test_a_bad_crc_after_the_tar_end_is_an_error_and_leaves_nothing(tmp_path):
    """Tar stops at its end marker: the rest of the gzip stream is still read, to its CRC."""
    archive = _archive(tmp_path / "d.tar.gz", {"d/a.txt": b"a" * 5000})
    data = bytearray(archive.read_bytes())
    data[-8] ^= 0xFF  # the CRC-32 in the gzip trailer
    archive.write_bytes(bytes(data))
    with pytest.raises(gzip.BadGzipFile):
        gzip.decompress(bytes(data))
    dest = tmp_path / "dest"
    dest.mkdir()
    with pytest.raises(FlowError, match="corrupt or truncated archive"):
        safe_unpack(archive, dest)
    assert not list(dest.iterdir())
    shutil.rmtree(dest)
