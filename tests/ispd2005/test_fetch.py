"""`flow fetch ispd2005` against a loopback HTTP server serving archives built from a small generated
original-format design: the happy path (unpacked, gunzipped, MMS form beside it, found by `flow run`),
and every way an archive can be bad, each a clear error that leaves nothing that looks finished."""

from __future__ import annotations

import gzip
import hashlib
import http.server
import io
import shutil
import tarfile
import threading
from functools import partial
from pathlib import Path

import pytest
from click.testing import CliRunner

from flow.bookshelf.locate import find_aux
from flow.cli import cli
from flow.errors import FlowError
from flow.ispd2005.fetch import fetch_design
from flow.ispd2005.select import placed_form
from flow.ispd2005.unpack import safe_unpack
from tests.ispd2005.original import write_original


def _tar(path: Path, members: list[tuple[str, bytes]]) -> bytes:
    with tarfile.open(path, "w:gz") as tf:
        for name, data in members:
            info = tarfile.TarInfo(name)
            info.size = len(data)
            tf.addfile(info, io.BytesIO(data))
    return path.read_bytes()


def _design_members(src: Path, design: str, skip: str = "", gz: str = "nets") -> list[tuple[str, bytes]]:
    """The files of the generated `adaptec1` renamed to `design`, under `<design>/`, `.<gz>` gzipped."""
    out = []
    for f in sorted(src.iterdir()):
        ext = f.suffix[1:]
        if ext == skip:
            continue
        data = f.read_bytes().replace(b"adaptec1", design.encode()) if ext == "aux" else f.read_bytes()
        name = f"{design}/{design}.{ext}"
        out.append((name + ".gz", gzip.compress(data)) if ext == gz else (name, data))
    return out


class _Handler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args) -> None:  # quiet
        pass

    def do_GET(self) -> None:
        if self.path.endswith("bigblue2.tar.gz"):  # promises more bytes than it sends
            body = b"\x1f\x8b" + b"x" * 500
            self.send_response(200)
            self.send_header("Content-Length", str(len(body) + 1000))
            self.end_headers()
            self.wfile.write(body)
            self.close_connection = True
            return
        super().do_GET()


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """(base URL, {design: archive bytes}) of a loopback server."""
    tmp = tmp_path_factory.mktemp("site")
    src = write_original(tmp / "src")
    root = tmp / "www"
    (root / "benchmarks").mkdir(parents=True)
    good = _tar(root / "adaptec1.tar.gz", _design_members(src.parent, "adaptec1"))
    bad = bytearray(good)
    bad[len(bad) // 2 : len(bad) // 2 + 64] = bytes(64)
    (root / "adaptec3.tar.gz").write_bytes(bytes(bad))  # corrupted in the middle
    (root / "benchmarks" / "adaptec2.tar.gz").write_bytes(good[: len(good) // 2])  # truncated
    _tar(root / "benchmarks" / "adaptec4.tar.gz", _design_members(src.parent, "adaptec4"))  # wrong design
    _tar(root / "benchmarks" / "bigblue1.tar.gz", _design_members(src.parent, "bigblue1", skip="nets"))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), partial(_Handler, directory=str(root)))
    threading.Thread(target=server.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{server.server_address[1]}/contests/05", good
    server.shutdown()


@pytest.fixture(autouse=True)
def _no_proxy(monkeypatch):
    for k in ("http_proxy", "HTTP_PROXY", "https_proxy", "HTTPS_PROXY", "all_proxy", "ALL_PROXY"):
        monkeypatch.delenv(k, raising=False)


def _nothing_finished(dest: Path, design: str) -> None:
    assert not (dest / "ispd2005" / design).exists()
    assert not list(dest.glob("ispd2005/.*"))  # no temporary folder left


def test_fetch_unpacks_converts_and_is_found(site, tmp_path):
    base, _ = site
    base = base.replace("/contests/05", "")
    dest = tmp_path / "bench"
    res = CliRunner().invoke(cli, ["fetch", "ispd2005", "--designs", "adaptec1", "--dest", str(dest),
                                   "--base-url", base])
    assert res.exit_code == 0, res.output
    final = dest / "ispd2005" / "adaptec1"
    assert f"export FLOW_BENCHMARKS={dest.resolve()}" in res.output
    assert "63 movable macros, 480 fixed pads" in res.output
    assert (final / "adaptec1.nets").is_file() and not (final / "adaptec1.nets.gz").exists()
    assert (final / "mms" / "adaptec1.aux").is_file() and (final / "source.json").is_file()
    assert not list((dest / "ispd2005").glob(".*"))
    aux = find_aux("adaptec1", dest)
    choice = placed_form(aux, tmp_path / "runs")
    assert choice.form == "mms-cached" and choice.aux.parent == aux.parent / "mms"  # no second conversion
    again = CliRunner().invoke(cli, ["fetch", "ispd2005", "--designs", "adaptec1", "--dest", str(dest),
                                     "--base-url", base])
    assert again.exit_code == 0 and "already fetched" in again.output


@pytest.mark.parametrize("design, message", [
    ("adaptec3", "corrupt or truncated archive"),
    ("adaptec2", "corrupt or truncated archive"),
    ("adaptec4", "not the contest file"),
    ("bigblue1", "names files the archive lacks: bigblue1.nets"),
    ("bigblue2", "truncated"),
    ("bigblue3", "HTTP 404"),
])
def test_bad_archives_are_clear_errors(site, tmp_path, design, message):
    base, _ = site
    with pytest.raises(FlowError, match=message):
        fetch_design(design, tmp_path, base.replace("/contests/05", ""), say=lambda s: None, timeout=10)
    _nothing_finished(tmp_path, design)


def test_sha256_file_is_checked(site, tmp_path):
    base, good = site
    base = base.replace("/contests/05", "")
    sums = {"adaptec1.tar.gz": "0" * 64}
    with pytest.raises(FlowError, match="does not match"):
        fetch_design("adaptec1", tmp_path, base, sums, say=lambda s: None)
    _nothing_finished(tmp_path, "adaptec1")
    f = tmp_path / "SHA256SUMS"
    f.write_text(f"{hashlib.sha256(good).hexdigest()}  adaptec1.tar.gz\n")
    res = CliRunner().invoke(cli, ["fetch", "ispd2005", "--designs", "adaptec1", "--dest", str(tmp_path),
                                   "--base-url", base, "--sha256", str(f)])
    assert res.exit_code == 0, res.output
    unknown = CliRunner().invoke(cli, ["fetch", "ispd2005", "--designs", "adaptec9", "--dest", str(tmp_path)])
    assert unknown.exit_code != 0 and "adaptec9" in str(unknown.exception)
    none = CliRunner().invoke(cli, ["fetch", "ispd2005", "--designs", ",", "--dest", str(tmp_path)])
    assert none.exit_code == 2 and "no design named" in none.output


def _evil(kind: str) -> tarfile.TarInfo:
    info = tarfile.TarInfo({"dotdot": "../evil.txt", "nested": "ok/../../evil.txt", "absolute": "/tmp/evil.txt",
                            }.get(kind, "evil"))
    if kind == "symlink":
        info.type, info.linkname = tarfile.SYMTYPE, "../../etc/passwd"
    elif kind == "hardlink":
        info.type, info.linkname = tarfile.LNKTYPE, "ok.txt"
    elif kind == "device":
        info.type, info.devmajor, info.devminor = tarfile.CHRTYPE, 1, 3
    elif kind == "fifo":
        info.type = tarfile.FIFOTYPE
    return info


@pytest.mark.parametrize("kind", ["dotdot", "nested", "absolute", "symlink", "hardlink", "device", "fifo"])
def test_unsafe_members_are_refused(tmp_path, kind):
    archive = tmp_path / "evil.tar.gz"
    with tarfile.open(archive, "w:gz") as tf:
        ok = tarfile.TarInfo("ok.txt")
        ok.size = 2
        tf.addfile(ok, io.BytesIO(b"ok"))
        bad = _evil(kind)
        data = b"pwned" if bad.isfile() else None
        if data:
            bad.size = len(data)
        tf.addfile(bad, io.BytesIO(data) if data else None)
    dest = tmp_path / "dest" / "inner"
    dest.mkdir(parents=True)
    with pytest.raises(FlowError, match="refused member"):
        safe_unpack(archive, dest)
    assert not (tmp_path / "dest" / "evil.txt").exists() and not (tmp_path / "evil.txt").exists()
    assert not (dest / "evil").exists()
    shutil.rmtree(tmp_path / "dest")
