"""Stage manifests: inputs with their sha256, effective parameters, outputs; and why a stage must rerun."""

from __future__ import annotations

import hashlib
import json
import math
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
    """Strict JSON (a NaN or infinity is written as null, never as a bare word other readers refuse)."""
    return json.dumps(finite(obj), indent=2, sort_keys=True, default=_default, allow_nan=False) + "\n"


def finite(obj):
    """``obj`` with numpy values as plain ones and every non-finite float replaced by None."""
    import numpy as np

    if isinstance(obj, np.generic | np.ndarray):
        obj = obj.tolist()
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [finite(v) for v in obj]
    return obj


def write_json(path: Path, obj) -> None:
    atomic_write_text(Path(path), dumps(obj))


def read_json(path: Path) -> dict | None:
    """The JSON object in ``path``; None when it is absent, unreadable or not an object."""
    try:
        obj = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    return obj if isinstance(obj, dict) else None


# metrics.json fields a reader relies on, and the types they must have (None allowed for all but status)
METRIC_TYPES: dict[str, tuple[type, ...]] = {
    "status": (str,), "hpwl": (int, float), "hpwl_weighted": (int, float), "macro_hpwl": (int, float),
    "legal": (bool,), "placer": (str,), "method": (str,), "reason": (str,), "total_seconds": (int, float),
    "stage_seconds": (dict,), "repair": (dict,), "repaired_in_finalize": (bool,), "versions": (dict,),
    "input_hashes": (dict,), "evaluation": (dict,), "method_info": (dict,), "place_info": (dict,),
    "stage": (str,), "error": (str,), "device": (str,), "congestion": (dict,),
}


def read_metrics(path: Path) -> dict:
    """A seed's metrics.json as every reader sees it: the dict when it is sound; ``{"status": "missing"}``
    when there is none; ``{"status": "corrupt", "reason": ...}`` naming the file when it is truncated, not
    a JSON object, or has a field of the wrong type (a number that is a string, a bool that is not)."""
    path = Path(path)
    if not path.exists():
        return {"status": "missing", "reason": "no metrics.json"}
    try:
        obj = json.loads(path.read_text())
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        return {"status": "corrupt", "reason": f"corrupt metrics.json {path}: {type(exc).__name__}: {exc}"[:400]}
    if not isinstance(obj, dict):
        return {"status": "corrupt", "reason": f"corrupt metrics.json {path}: not a JSON object"}
    for key, types in METRIC_TYPES.items():
        v = obj.get(key)
        bad = (v is None and key == "status") or (v is not None and (not isinstance(v, types) or (
            bool not in types and isinstance(v, bool)) or (isinstance(v, float) and not math.isfinite(v))))
        if bad:
            return {"status": "corrupt", "reason": f"corrupt metrics.json {path}: field {key!r} is {v!r}"[:400]}
    return obj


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
