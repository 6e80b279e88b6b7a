"""`flow fetch ispd2005`: download the contest archives, check them, unpack safely, convert to MMS.

Per design, everything happens in a temporary folder inside `dest` (download, unpack, MMS conversion)
and the finished `dest/ispd2005/<design>/` (original files, `mms/` its MMS form, `source.json` the
provenance) appears by one rename at the end, so a failed or interrupted fetch leaves nothing that
looks finished.
"""

from __future__ import annotations

import hashlib
import http.client
import json
import shutil
import tempfile
import time
import urllib.error
import urllib.request
from collections.abc import Callable
from pathlib import Path

from flow.bookshelf.text import atomic_write_text
from flow.errors import FlowError
from flow.ispd2005.sources import BASE_URL, BOOKSHELF, archive_name, archive_url, expected_terminals
from flow.ispd2005.unpack import gunzip_members, safe_unpack

Say = Callable[[str], None]


def download(url: str, target: Path, timeout: float = 60.0) -> tuple[int, str]:
    """Stream `url` into `target`; (bytes, sha256). A short body (against Content-Length) is an error."""
    h, n, expected = hashlib.sha256(), 0, None
    req = urllib.request.Request(url, headers={"User-Agent": "macrodiff-flow"})
    try:
        with urllib.request.urlopen(req, timeout=timeout) as r, Path(target).open("wb") as out:
            expected = r.headers.get("Content-Length")
            while chunk := r.read(1 << 20):
                h.update(chunk)
                out.write(chunk)
                n += len(chunk)
    except http.client.IncompleteRead as exc:
        got = n + len(exc.partial)
        raise FlowError(f"{url}: download truncated after {got} bytes (server said {expected})") from None
    except urllib.error.HTTPError as exc:
        raise FlowError(f"{url}: HTTP {exc.code} {exc.reason}") from None
    except (urllib.error.URLError, OSError, http.client.HTTPException) as exc:
        raise FlowError(f"{url}: download failed: {getattr(exc, 'reason', exc)}") from None
    if expected is not None and n != int(expected):
        raise FlowError(f"{url}: download truncated: {n} bytes of {expected}")
    return n, h.hexdigest()


def read_sums(path: Path) -> dict[str, str]:
    """`sha256sum` lines (`<hex>  <file name>`) by file name."""
    sums = {}
    for k, line in enumerate(Path(path).read_text().splitlines(), 1):
        parts = line.split()
        if not parts or line.lstrip().startswith("#"):
            continue
        if len(parts) != 2 or len(parts[0]) != 64:
            raise FlowError(f"{path}:{k}: expected '<sha256 hex>  <file name>', got {line!r}")
        sums[Path(parts[1].lstrip("*")).name] = parts[0].lower()
    return sums


def _bookshelf(design: str, files: list[Path], archive: str) -> Path:
    """The design's `.aux` among the unpacked files, with every file it names present."""
    from flow.bookshelf.reader import read_aux

    auxes = [f for f in files if f.name == f"{design}.aux"]
    if not auxes:
        names = ", ".join(sorted(f.name for f in files)[:10]) or "nothing"
        raise FlowError(f"{archive}: no {design}.aux inside (found: {names})")
    aux = auxes[0]
    named = read_aux(aux)
    missing = [Path(str(named.get(f"{e}:name", f"{design}.{e}"))).name for e in BOOKSHELF if named.get(e) is None]
    if missing:
        raise FlowError(f"{archive}: {aux.name} names files the archive lacks: {', '.join(missing)}")
    return aux


def _check_terminals(design: str, terminal: int, archive: str) -> None:
    """A FlowError when the design has another number of terminals than the contest's."""
    want = expected_terminals(design)
    if want is not None and terminal != want:
        raise FlowError(f"{archive}: {design}.nodes has {terminal} terminals; the contest's {design} "
                        f"has {want} (macros + pads, flow/data/paper_benchmark_stats.csv): not the contest file")


def _unpack_convert(design: str, archive: Path, url: str, work: Path, say: Say) -> tuple[Path, dict]:
    """Unpack into `work/unpacked`, move the design's folder to `work/<design>`, add its MMS form (the
    design read once: its terminals checked, then converted)."""
    from flow.bookshelf.reader import read_design
    from flow.ispd2005.select import BESIDE, cache_key, convert_into

    unpacked = work / "unpacked"
    unpacked.mkdir()
    aux = _bookshelf(design, gunzip_members(safe_unpack(archive, unpacked, url), url), url)
    staged = work / design
    aux.parent.rename(staged)
    aux = staged / aux.name
    whole = read_design(aux)
    _check_terminals(design, int(whole.terminal.sum()), url)
    key, stats = cache_key(aux)
    rec = convert_into(aux, staged / BESIDE, key, design, design=whole, stats=stats)
    for w in rec["warnings"]:
        say(f"warning: {w}")
    return staged, rec


def _install(staged: Path, final: Path) -> None:
    """Rename `staged` to `final`, replacing (and on failure restoring) a previous copy."""
    previous = staged.with_name("previous")
    if final.exists():
        final.rename(previous)
    try:
        staged.rename(final)
    except OSError:
        if previous.exists():
            previous.rename(final)
        raise


def fetch_design(design: str, dest: Path, base_url: str = BASE_URL, sums: dict[str, str] | None = None,
                 force: bool = False, say: Say = print, timeout: float = 60.0) -> Path:
    """Fetch one design into `dest/ispd2005/<design>/` (see the module docstring); its folder."""
    from flow.ispd2005.select import BESIDE

    final = Path(dest) / "ispd2005" / design
    if not force and (final / f"{design}.aux").is_file() and (final / BESIDE / f"{design}.mms.json").is_file():
        say(f"{design}: already fetched in {final} (--force fetches it again)")
        return final
    url, name = archive_url(design, base_url), archive_name(design)
    if sums is not None and name not in sums:
        raise FlowError(f"--sha256: no checksum for {name}")
    final.parent.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=f".fetch-{design}.", dir=final.parent))
    try:
        t0 = time.perf_counter()
        size, digest = download(url, work / name, timeout)
        say(f"{design}: {url}: {size / 1e6:.1f} MB in {time.perf_counter() - t0:.1f} s, sha256 {digest}")
        if sums is not None and sums[name] != digest:
            raise FlowError(f"{url}: sha256 {digest} does not match --sha256's {sums[name]}")
        staged, rec = _unpack_convert(design, work / name, url, work, say)
        provenance = {"design": design, "url": url, "bytes": size, "sha256": digest,
                      "fetched": time.strftime("%Y-%m-%dT%H:%M:%S"), "mms": {k: rec[k] for k in ("macros", "pads")}}
        atomic_write_text(staged / "source.json", json.dumps(provenance, indent=2) + "\n")
        _install(staged, final)
        say(f"{design}: {final} (MMS form: {final / BESIDE / (design + '.aux')}: {rec['macros']} movable macros, "
            f"{rec['pads']} fixed pads)")
        return final
    finally:
        shutil.rmtree(work, ignore_errors=True)
