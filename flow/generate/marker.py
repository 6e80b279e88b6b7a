"""What a generated design's folder says about it: `<name>.ref.json` beside the `.aux` (written by
`flow generate`), or the `generated` record of `<name>.mms.json` (an MMS conversion made by the flow).

On a `--like` design whose macros are fixed terminals of the real design (original-format ISPD2005),
the nets are drawn around the macros' own positions, so the design's `.pl` IS the answer the nets
encode and the `initial` method is an oracle there. `--shuffle-macros` draws the nets around new legal
macro positions instead (the `.pl` keeps the real ones).
"""

from __future__ import annotations

from pathlib import Path

from flow.stages.manifest import read_json

ORACLE_NOTE = ("its nets were generated (`flow generate --like`) around the macros' own positions, so the "
               "design's .pl is the answer the nets encode and `initial` is an oracle here, not a baseline "
               "(generate with --shuffle-macros for a design whose nets do not encode the macro answer)")


def _read(path: Path) -> dict | None:
    obj = read_json(path)
    return obj if isinstance(obj, dict) else None


def generated_record(folder: Path, name: str) -> dict | None:
    """{"like", "shuffle_macros", "initial_is_oracle", "source"} of a generated design, None otherwise."""
    folder = Path(folder)
    ref = _read(folder / f"{name}.ref.json")
    if ref is not None:
        params = ref.get("params") or {}
        like = params.get("like")
        if like is None:
            return None
        shuffle = bool(params.get("shuffle_macros", False))
        oracle = ref.get("initial_is_oracle", not shuffle)
        return {"like": like, "shuffle_macros": shuffle, "initial_is_oracle": bool(oracle),
                "source": str(folder / f"{name}.ref.json")}
    mms = _read(folder / f"{name}.mms.json")
    return (mms or {}).get("generated") or None


def oracle_note(folder: Path, name: str) -> str | None:
    """The warning for `initial` on this design, None when `initial` is a fair baseline there."""
    rec = generated_record(folder, name)
    if not rec or not rec.get("initial_is_oracle"):
        return None
    return f"{name}: {ORACLE_NOTE} [{rec.get('source')}]"
