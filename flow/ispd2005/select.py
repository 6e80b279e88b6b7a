"""Which form of a design the flow places: an original-format ISPD2005 design is placed in its MMS
form, as the paper places it (unless `as_given`). Real MMS files in `mms_dir` win; otherwise a
conversion already beside the design (`<design folder>/mms/`, as `flow fetch ispd2005` writes it) or
in `<runs>/_mms/<name>/` is used, else one is made there. `<name>.mms.json` records the sha256 of the
source files and of the converter, so a changed source or converter makes it again."""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from flow.bookshelf.reader import read_aux
from flow.errors import FlowError
from flow.generate.marker import generated_record
from flow.ispd2005.detect import original_ispd2005, read_geometry
from flow.stages.manifest import hash_files, read_json, write_json

CACHE = "_mms"
BESIDE = "mms"


@dataclass
class Choice:
    """The `.aux` to place and what to tell the user about it."""

    aux: Path
    form: str  # "as-given" | "not-ispd2005" | "mms-dir" | "mms-cached" | "mms-converted"
    lines: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


def cache_key(aux: Path, nodes: Path | None = None) -> dict:
    """What a conversion depends on: the source files, the converter's code, an MMS `.nodes` if used."""
    from flow.stages.runner import code_hash

    files = {k: Path(v) for k, v in read_aux(aux).items() if v is not None and ":" not in k}
    return {"source": hash_files(files), "converter": code_hash("flow.ispd2005.mms"),
            "mms_nodes": hash_files({"nodes": nodes}) if nodes else None}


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


def valid_conversion(folder: Path, name: str, key: dict) -> dict | None:
    """The record of a finished conversion in `folder` made from the same inputs, else None."""
    rec = read_json(Path(folder) / f"{name}.mms.json")
    if not rec or rec.get("key") != key:
        return None
    outs = {k: Path(folder) / k for k in rec.get("outputs", {})}
    ok = all(p.is_file() for p in outs.values()) and hash_files(outs) == rec["outputs"]
    return rec if ok else None


def convert_into(aux: Path, folder: Path, key: dict, paper_name: str, generated: dict | None = None,
                 nodes: Path | None = None) -> dict:
    """Read the whole design, convert, write into a temp folder and rename it to `folder`; the record."""
    from flow.bookshelf import read_design
    from flow.ispd2005.mms import convert_mms, count_mismatch, macros_from_mms_nodes, rule_macros

    design = read_design(aux)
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
               "outputs": hash_files({p.name: p for p in written})}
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
        return Choice(aux, "not-ispd2005")
    generated = generated_record(aux.parent, name)
    paper_name = Path(generated["like"]).stem if generated else name
    head = f"{name}: original-format ISPD2005 design ({why})"
    tail = "(--as-given places the design as it is)"
    nodes = None
    if mms_dir is not None:
        full, nodes = _find_mms(Path(mms_dir), [name, paper_name])
        if full is not None:
            return Choice(full, "mms-dir", [f"{head}; placing the real MMS files {full} (--mms-dir)"])
    key = cache_key(aux, nodes)
    places = [] if nodes else [aux.parent / BESIDE]
    for folder in [*places, Path(runs) / CACHE / name]:
        rec = valid_conversion(folder, name, key)
        if rec is not None:
            done = folder / f"{name}.aux"
            line = f"{head}; placing its MMS form ({_summary(rec)}), converted before: {done} {tail}"
            return Choice(folder / f"{name}.aux", "mms-cached", [line], list(rec.get("warnings", [])))
    folder = Path(runs) / CACHE / name
    t0 = time.perf_counter()
    try:
        rec = convert_into(aux, folder, key, paper_name, generated, nodes)
    except FlowError as exc:
        raise FlowError(f"{head}; its MMS form cannot be made: {exc}") from None
    rule = f"macros as in {nodes} (--mms-dir)" if nodes else "MMS rule: in-core terminals movable, pads 0x0"
    line = (f"{head}; converted to its MMS form ({rule}): {_summary(rec)}, in {time.perf_counter() - t0:.1f} s "
            f"-> {folder / (name + '.aux')} {tail}")
    return Choice(folder / f"{name}.aux", "mms-converted", [line], list(rec["warnings"]))
