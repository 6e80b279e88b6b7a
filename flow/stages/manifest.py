"""Stage manifests: inputs with their sha256, effective parameters, outputs; and why a stage must rerun."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from flow.bookshelf.text import atomic_write_text

_HASH_CACHE: dict[tuple[str, int, int], str] = {}


def sha256_file(path: Path) -> str:
    """sha256 of a file, cached per (path, size, mtime) within a process."""
    path = Path(path)
    st = path.stat()
    key = (str(path.resolve()), st.st_size, st.st_mtime_ns)
    if key not in _HASH_CACHE:
        h = hashlib.sha256()
        with path.open("rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
        _HASH_CACHE[key] = h.hexdigest()
    return _HASH_CACHE[key]


def hash_files(paths: dict[str, Path]) -> dict[str, str]:
    return {k: sha256_file(p) for k, p in sorted(paths.items())}


def jsonable(obj):
    """A JSON round trip (numpy scalars and paths become plain values), for stable comparisons."""
    return json.loads(json.dumps(obj, sort_keys=True, default=_default))


def _default(o):
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def dumps(obj) -> str:
    return json.dumps(obj, indent=2, sort_keys=True, default=_default) + "\n"


def write_json(path: Path, obj) -> None:
    atomic_write_text(Path(path), dumps(obj))


def read_json(path: Path) -> dict | None:
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def _diff(old: dict, new: dict, prefix: str = "") -> str | None:
    for k in sorted(set(old) | set(new)):
        a, b = old.get(k, "<absent>"), new.get(k, "<absent>")
        if isinstance(a, dict) and isinstance(b, dict):
            d = _diff(a, b, f"{prefix}{k}.")
            if d:
                return d
        elif a != b:
            return f"{prefix}{k}: {a!r} -> {b!r}"
    return None


def why_rerun(manifest_path: Path, inputs: dict[str, str], params: dict, folder: Path, force: bool) -> str | None:
    """None if the stage's recorded run is still valid, else the reason it must run."""
    if force:
        return "--force"
    man = read_json(manifest_path)
    if man is None:
        return "no manifest (never ran, or was interrupted)"
    if man.get("status") != "done":
        return f"last run status {man.get('status')!r}"
    old_in = man.get("inputs", {})
    for k in sorted(set(old_in) | set(inputs)):
        if old_in.get(k) != inputs.get(k):
            what = "new input" if k not in old_in else ("input gone" if k not in inputs else "input changed")
            return f"{what}: {k}"
    d = _diff(man.get("params", {}), jsonable(params))
    if d:
        return f"params changed: {d}"
    for name, digest in man.get("outputs", {}).items():
        p = folder / name
        if not p.exists():
            return f"output missing: {name}"
        if sha256_file(p) != digest:
            return f"output modified: {name}"
    return None
