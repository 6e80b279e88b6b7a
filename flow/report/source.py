"""What a report covers: a runs folder (`<runs>/<design>/<method>/seed<k>/`) or a table (folder or CSV) and
the runs it was made from, as (design, method, seed) rows in the table's order."""

from __future__ import annotations

import re
from dataclasses import dataclass, replace
from pathlib import Path

import pandas as pd

from flow.errors import FlowError
from flow.stages.folders import METRICS
from flow.stages.manifest import read_json, read_metrics

SEED_DIR = re.compile(r"seed(\d+)$")


@dataclass
class Source:
    """The runs folder, the table it came from (None for a bare runs folder) and the rows to report."""

    runs: Path
    table: Path | None
    rows: list[tuple[str, str, int]]  # (design, method name, seed)
    given: Path
    preset: dict | None = None  # the table's `.json` when a preset (`flow paper NAME`) wrote it


def _visible(p: Path) -> bool:
    return p.is_dir() and not p.name.startswith(("_", "."))


def seed_folders(method_dir: Path) -> list[tuple[int, Path]]:
    """The `seed<k>` folders of one method folder, by seed."""
    found = [(int(m.group(1)), p) for p in method_dir.iterdir() if p.is_dir() and (m := SEED_DIR.match(p.name))]
    return sorted(found)


def is_runs_folder(folder: Path) -> bool:
    return folder.is_dir() and any(seed_folders(m) for d in folder.iterdir() if _visible(d)
                                   for m in d.iterdir() if _visible(m))


def scan_runs(runs: Path, only_design: str | None = None) -> list[tuple[str, str, int]]:
    """Every seed folder under `runs` (method names from metrics.json where one says, else the folder name)."""
    rows = []
    for d in sorted(p for p in runs.iterdir() if _visible(p)):
        if only_design and d.name != only_design:
            continue
        for m in sorted(p for p in d.iterdir() if _visible(p)):
            seeds = seed_folders(m)
            names = [read_metrics(f / METRICS).get("method") for _, f in seeds]
            name = next((n for n in names if n), m.name)
            rows += [(d.name, name, s) for s, _ in seeds]
    return rows


def read_table_csv(path: Path, need: tuple[str, ...] = ("design", "method")) -> pd.DataFrame:
    """A CSV that `flow table` wrote; a FlowError naming the file when it is not one."""
    try:
        df = pd.read_csv(path, dtype={"design": str, "method": str})
    except (OSError, ValueError, UnicodeDecodeError, pd.errors.ParserError) as exc:
        raise FlowError(f"{path} is not a table written by flow table ({type(exc).__name__}: {exc})"[:300]) from None
    missing = [c for c in need if c not in df.columns]
    if missing or df[list(need)].isna().any().any():
        raise FlowError(f"{path} is not a table written by flow table (no {', '.join(missing) or 'complete'} "
                        f"{'column' if missing else 'design and method on every row'})")
    return df


def _table_rows(table_csv: Path, runs: Path) -> list[tuple[str, str, int]]:
    """The table's (design, method, seed) rows: from table.seeds.csv, else its design x method pairs and the
    seeds found in the runs folder."""
    seeds_csv = table_csv.with_suffix(".seeds.csv")
    if seeds_csv.is_file():
        df = read_table_csv(seeds_csv, ("design", "method", "seed"))
        seeds = pd.to_numeric(df["seed"], errors="coerce")
        if seeds.isna().any() or (seeds < 0).any() or (seeds % 1 != 0).any():
            raise FlowError(f"{seeds_csv} is not a table written by flow table (a seed that is not a whole number)")
        return [(r.design, r.method, int(s)) for r, s in zip(df.itertuples(), seeds, strict=True)]
    from flow.methods.registry import method_slug

    df = read_table_csv(table_csv)
    rows = []
    for r in df.itertuples():
        folder = runs / r.design / method_slug(r.method)
        rows += [(r.design, r.method, s) for s, _ in (seed_folders(folder) if folder.is_dir() else [])]
    return rows


def preset_of(table_csv: Path) -> dict | None:
    """The `.json` a preset (`flow paper NAME`) writes beside its table CSV, None for a plain table."""
    data = read_json(table_csv.with_suffix(".json"))
    return data if isinstance(data, dict) and data.get("preset") else None


def recorded_runs(table_csv: Path, preset: dict | None) -> list[Path]:
    """The runs folder a preset's `.json` names (relative to the working folder or to the table)."""
    runs = (preset or {}).get("runs")
    if not runs:
        return []
    runs = Path(runs)
    return [runs] if runs.is_absolute() else [Path.cwd() / runs, table_csv.parent / runs]


def _runs_of_table(table_csv: Path, runs: Path | None, preset: dict | None) -> Path:
    """The runs folder of a table: `runs` when given, else `runs/` beside the table or in the working folder
    (the first that holds one of the table's designs)."""
    if runs is not None:
        if not is_runs_folder(runs):
            raise FlowError(f"{runs}: not a runs folder (no <design>/<method>/seed<k>/ inside)")
        return runs
    designs = set(read_table_csv(table_csv)["design"])
    tried = []
    for cand in (*recorded_runs(table_csv, preset), table_csv.parent / "runs", table_csv.parent.parent / "runs",
                 Path.cwd() / "runs"):
        tried.append(str(cand))
        if cand.is_dir() and any((cand / d).is_dir() for d in designs):
            return cand
    raise FlowError(f"{table_csv}: cannot find its runs folder (tried {', '.join(tried)}); pass --runs")


def find_source(given: Path, runs: Path | None = None) -> Source:
    """A runs folder, a folder holding `table.csv` or `runs/`, a design folder of a runs folder, or a table CSV."""
    given = Path(given)
    if given.is_file():
        table = given.with_name(given.name.replace(".seeds.csv", ".csv"))
        if table.suffix != ".csv" or not table.is_file():
            raise FlowError(f"{given}: expected a table CSV (flow table --out) or a runs folder")
        preset = preset_of(table)
        found = _runs_of_table(table, runs, preset)
        return Source(found, table, _table_rows(table, found), given, preset)
    if not given.is_dir():
        raise FlowError(f"{given}: no such file or folder")
    if (given / "table.csv").is_file():
        return replace(find_source(given / "table.csv", runs), given=given)
    for cand in (given, given / "runs"):
        if is_runs_folder(cand):
            return Source(cand, None, scan_runs(cand), given)
    if any(seed_folders(m) for m in given.iterdir() if _visible(m)):  # one design of a runs folder
        return Source(given.parent, None, scan_runs(given.parent, only_design=given.name), given)
    raise FlowError(f"{given}: neither a runs folder (<design>/<method>/seed<k>/) nor a table (table.csv)")
