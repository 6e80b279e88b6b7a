"""The run-folder schema, written once: where a seed's files live and what each stage writes there.

``<out>/<design>/<method>/seed<k>/``: per stage ``NN-<stage>.pl`` (the evaluate stage: ``metrics.json``),
``NN-<stage>.json``, ``NN-<stage>.png``, ``NN-<stage>.manifest.json``; ``run.log``; ``.lock`` while a run
writes it. Every reader (tables, report, presets, the bench) finds a seed's files through these names.
"""

from __future__ import annotations

from pathlib import Path

from flow.errors import FlowError
from flow.stages.context import RunConfig, SeedOutcome, stage_tag
from flow.stages.manifest import write_json

METRICS = "metrics.json"
RUN_LOG = "run.log"
LOCK = ".lock"
# the stages in order, and the file each one's result is
STAGE_OUTPUTS = {"sample": "01-sample.pl", "legalize": "02-legalize.pl", "place": "03-place.pl",
                 "finalize": "04-final.pl", "evaluate": METRICS}


def stage_file(folder: Path, stage: str, kind: str = "output") -> Path:
    """A stage's file: ``output`` (its placement, or metrics.json), ``json`` (effective parameters), ``png``
    (picture) or ``manifest``. ``stage_file(f, "finalize")`` is ``f/04-final.pl``."""
    if kind == "output":
        return Path(folder) / STAGE_OUTPUTS[stage]
    tag = stage_tag(list(STAGE_OUTPUTS).index(stage) + 1, stage)
    return Path(folder) / (f"{tag}.manifest.json" if kind == "manifest" else f"{tag}.{kind}")


def safe_name(name: str, what: str) -> str:
    """``name`` if it can be one folder name; a FlowError otherwise (a design, method or variant name
    becomes a folder and is never a path)."""
    bad = not name or name in (".", "..") or any(c in name for c in "/\\\0") or name != name.strip()
    if bad:
        raise FlowError(f"{what} name {name!r} cannot be a folder name (no path separators, '.', '..', NUL "
                        "or surrounding spaces)")
    return name


def seed_dir(out: Path, design: str, method: str, seed: int) -> Path:
    """``out/<design>/<method>/seed<k>``; every part a plain folder name, and the result inside ``out``."""
    from flow.methods.registry import method_slug

    folder = Path(out) / safe_name(design, "design") / safe_name(method_slug(method), "method") / f"seed{seed}"
    if not folder.resolve().is_relative_to(Path(out).resolve()):
        raise FlowError(f"run folder {folder} would lie outside --out {out}")
    return folder


def check_writable(out: Path) -> None:
    """A one-line error naming ``out`` when it cannot be made or written, before any work."""
    import tempfile

    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".write-check.", suffix=".tmp"):
            pass
    except OSError as exc:
        raise FlowError(f"--out {out}: cannot write there ({exc.strerror or exc})") from None



def failed_outcome(folder: Path, design: str, cfg: RunConfig, seed: int, reason: str, *, stage: str,
                   error: str = "") -> SeedOutcome:
    """The one shape of a failed seed: its metrics.json (status failed, the reason) written in its folder
    (a warning when even that cannot be written), and the outcome."""
    import sys

    metrics = {"status": "failed", "reason": reason, "stage": stage, "error": error, "design": design,
               "method": cfg.method, "seed": seed, "placer": cfg.placer}
    try:
        Path(folder).mkdir(parents=True, exist_ok=True)
        write_json(Path(folder) / METRICS, metrics)
    except OSError as err:
        print(f"warning: {folder}: cannot record the failure ({err})", file=sys.stderr)
    return SeedOutcome(design, cfg.method, seed, Path(folder), "failed", metrics, reason=reason, stage=stage)
