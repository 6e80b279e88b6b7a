"""Which form of a design the flow places: an original-format ISPD2005 design is placed in its MMS
form, as the paper places it (unless `as_given`). Real MMS files in `mms_dir` win; otherwise a
conversion already beside the design (`<design folder>/mms/`, as `flow fetch ispd2005` writes it) or
in `<runs>/_mms/<name>/` is used, else one is made there. `<name>.mms.json` records the sha256 of the
source files and of the converter, so a changed source or converter makes it again; it also records each
source file's size and mtime, and while those are unchanged the recorded sha256 is taken as the file's,
so checking a cached conversion reads no source file. The design is read once: the geometry read for
the check (no netlist) gets its netlist for a conversion, or for the runner (`Choice.design`)."""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from flow.bookshelf.reader import read_aux, read_netlist
from flow.design import Design
from flow.errors import FlowError
from flow.generate.marker import generated_record
from flow.ispd2005.detect import original_ispd2005, read_geometry
from flow.stages.manifest import hash_files, read_json, sha256_file, write_json

CACHE = "_mms"
BESIDE = "mms"


@dataclass
class Choice:
    """The `.aux` to place and what to tell the user about it."""

    aux: Path
    form: str  # "as-given" | "not-ispd2005" | "mms-dir" | "mms-cached" | "mms-converted"
    lines: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    design: Design | None = None  # not-ispd2005: the design as read for the check, without its netlist


def cache_key(aux: Path, nodes: Path | None = None, records: tuple[dict, ...] = ()) -> tuple[dict, dict]:
    """(key, stats): what a conversion depends on (the source files, the converter's code, an MMS `.nodes`
    if used) and those files' [size, mtime_ns] by role. A file whose size and mtime are the ones an earlier
    conversion's record in `records` gives keeps the sha256 recorded there instead of being read again."""
    from flow.stages.runner import code_hash

    files = {k: Path(v) for k, v in read_aux(aux).items() if v is not None and ":" not in k}
    stats: dict[str, list[int]] = {}
    source = {k: _sha256(k, p, records, stats) for k, p in sorted(files.items())}
    mms_nodes = {"nodes": _sha256("mms_nodes", Path(nodes), records, stats)} if nodes else None
    return {"source": source, "converter": code_hash("flow.ispd2005.mms"), "mms_nodes": mms_nodes}, stats


def _sha256(role: str, path: Path, records: tuple[dict, ...], stats: dict[str, list[int]]) -> str:
    """The sha256 of the file `path` (its `role`: nodes, nets, ..., mms_nodes): a record's, where the
    record saw the file at its present size and mtime, else read; its [size, mtime_ns], taken before
    it is read, goes into `stats`."""
    st = path.stat()
    stats[role] = now = [st.st_size, st.st_mtime_ns]
    for rec in records:
        seen = rec.get("source_stat")
        key = rec.get("key")
        if not isinstance(seen, dict) or seen.get(role) != now or not isinstance(key, dict):
            continue
        hashes = key.get("mms_nodes") if role == "mms_nodes" else key.get("source")
        got = hashes.get("nodes" if role == "mms_nodes" else role) if isinstance(hashes, dict) else None
        if isinstance(got, str):
            return got
    return sha256_file(path)


def _find_mms(mms_dir: Path, names: list[str]) -> tuple[Path | None, Path | None]:
    """(complete MMS .aux for names[0], else an MMS .nodes for any of the names) in `mms_dir`."""
    for sub in (mms_dir / names[0], mms_dir):
        if (sub / f"{names[0]}.aux").is_file():
            return sub / f"{names[0]}.aux", None
    for n in names:
        for sub in (mms_dir / n, mms_dir):
            if (sub / f"{n}.nodes").is_file():
                return None, sub / f"{n}.nodes"
    return None, None


def valid_conversion(folder: Path, name: str, key: dict, rec: dict | None = None) -> dict | None:
    """The record of a finished conversion in `folder` (`rec`: its record, already read) made from the
    same inputs, else None."""
    rec = rec if rec is not None else read_json(Path(folder) / f"{name}.mms.json")
    if not rec or rec.get("key") != key:
        return None
    outs = {k: Path(folder) / k for k in rec.get("outputs", {})}
    ok = all(p.is_file() for p in outs.values()) and hash_files(outs) == rec["outputs"]
    return rec if ok else None


def convert_into(aux: Path, folder: Path, key: dict, paper_name: str, generated: dict | None = None,
                 nodes: Path | None = None, design: Design | None = None, stats: dict | None = None) -> dict:
    """Convert the whole design `design` (read from `aux` when not given), write into a temp folder and
    rename it to `folder`; the record (`stats`: the source files' as cache_key gives them)."""
    from flow.bookshelf import read_design
    from flow.ispd2005.mms import convert_mms, count_mismatch, macros_from_mms_nodes, rule_macros

    design = design if design is not None else read_design(aux)
    macro = macros_from_mms_nodes(design, nodes) if nodes else rule_macros(design)
    macros, pads = int(macro.sum()), int((design.terminal & ~macro).sum())
    warn = [] if nodes else [w for w in (count_mismatch(paper_name, macros, pads),) if w]
    folder = Path(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=folder.parent))
    try:
        written = convert_mms(design, tmp, macro)
        rec = {"source_aux": str(aux), "key": key, "macros": macros, "pads": pads, "paper_name": paper_name,
               "macro_rule": f"movable where {nodes} says so" if nodes else "terminals wholly inside the core rows",
               "warnings": warn, "generated": generated, "made": time.strftime("%Y-%m-%dT%H:%M:%S"),
               "outputs": hash_files({p.name: p for p in written}), "source_stat": stats}
        write_json(tmp / f"{design.name}.mms.json", rec)
        old = folder.with_name(f".{folder.name}.old.{os.getpid()}")
        if folder.exists():
            folder.rename(old)
        tmp.rename(folder)
        shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return rec


def _summary(rec: dict) -> str:
    return f"{rec.get('macros')} movable macros, {rec.get('pads')} fixed pads"


def placed_form(aux: Path, runs: Path, as_given: bool = False, mms_dir: Path | None = None) -> Choice:
    """The `.aux` the flow places for the design `aux` (see the module docstring)."""
    aux = Path(aux)
    name = aux.stem
    if as_given:
        return Choice(aux, "as-given")
    geo = read_geometry(aux)
    why = original_ispd2005(geo) if geo is not None else None
    if why is None:
        return Choice(aux, "not-ispd2005", design=geo)
    generated = generated_record(aux.parent, name)
    paper_name = Path(generated["like"]).stem if generated else name
    head = f"{name}: original-format ISPD2005 design ({why})"
    tail = "(--as-given places the design as it is)"
    nodes = None
    if mms_dir is not None:
        full, nodes = _find_mms(Path(mms_dir), [name, paper_name])
        if full is not None:
            return Choice(full, "mms-dir", [f"{head}; placing the real MMS files {full} (--mms-dir)"])
    folders = [*([] if nodes else [aux.parent / BESIDE]), Path(runs) / CACHE / name]
    records = [read_json(f / f"{name}.mms.json") for f in folders]
    key, stats = cache_key(aux, nodes, tuple(r for r in records if r))
    for folder, rec in zip(folders, records, strict=True):
        if valid_conversion(folder, name, key, rec) is not None:
            _note_stats(folder / f"{name}.mms.json", rec, stats)
            done = folder / f"{name}.aux"
            line = f"{head}; placing its MMS form ({_summary(rec)}), converted before: {done} {tail}"
            return Choice(done, "mms-cached", [line], list(rec.get("warnings", [])))
    folder = folders[-1]
    t0 = time.perf_counter()
    try:
        rec = convert_into(aux, folder, key, paper_name, generated, nodes, read_netlist(aux, geo), stats)
    except FlowError as exc:
        raise FlowError(f"{head}; its MMS form cannot be made: {exc}") from None
    rule = f"macros as in {nodes} (--mms-dir)" if nodes else "MMS rule: in-core terminals movable, pads 0x0"
    line = (f"{head}; converted to its MMS form ({rule}): {_summary(rec)}, in {time.perf_counter() - t0:.1f} s "
            f"-> {folder / (name + '.aux')} {tail}")
    return Choice(folder / f"{name}.aux", "mms-converted", [line], list(rec["warnings"]))


def _note_stats(path: Path, rec: dict, stats: dict) -> None:
    """Record the source files' present size and mtime in a valid conversion's record `path` (made
    before records held them, or its sources touched since), so the next check reads none of them;
    best effort (the folder may be read-only)."""
    if rec.get("source_stat") == stats:
        return
    try:
        write_json(path, {**rec, "source_stat": stats})
    except OSError:
        pass
