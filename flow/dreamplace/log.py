"""Reading DREAMPlace's log (Python logging `[LEVEL  ] DREAMPlace - msg` lines and the C++
`[ERROR  ] msg` / `[WARNING] msg` lines of its ops), in the formats of DREAMPlace 4.x:

- per-iteration metrics, EvalMetrics.__str__: `iteration  812, (   3,  0,  0), Obj ..., wHPWL 2.252148E+06,
  Overflow 7.0E-02, ...`; after legalization / detailed placement only `iteration  813, wHPWL ..., time ...`;
- illegal results: `legality check failed in greedy legalization, return illegal results after greedy
  legalization.`, C++ legality checks `row 77 (1232, 1248), overlap node 16589 (...) with node 21745 (...)`,
  `overlap node ... with node ...`, `detect overlap at site ...`, `failed to align to row`, macro legalization
  `macro 32255 (...) overlaps with macro 32263 (...)`, and legal-flag lines such as `legal = 0`;
- divergence: `possible DIVERGENCE detected, roll back to the best position recorded`, or a NaN/inf wHPWL or
  overflow in an iteration line.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

_NUM = r"([-+]?(?:\d+\.?\d*(?:[eE][-+]?\d+)?|\.\d+(?:[eE][-+]?\d+)?|nan|inf|-inf))"
_WHPWL = re.compile(r"\bwHPWL\s+" + _NUM, re.IGNORECASE)
_OVERFLOW = re.compile(r"\bOverflow\s+" + _NUM, re.IGNORECASE)
_ITER = re.compile(r"\biteration\s+(\d+)")

ILLEGAL = (
    ("illegal result", re.compile(r"return illegal results", re.IGNORECASE)),
    ("legal flag 0", re.compile(r"\blegal(?:ity)?(?:[ _]flag)?\s*(?:=|:|is)\s*(?:0|false)\b", re.IGNORECASE)),
    ("macro overlap", re.compile(r"\bmacro \d+\s*\(.*\)\s*(?:var \d+ )?overlaps with macro \d+")),
    ("row overlap", re.compile(r"^\[ERROR\s*\].*\brow \d+.*overlap node \d+")),
    ("overlap", re.compile(r"^\[ERROR\s*\].*\boverlap node \d+ .*with node \d+")),
    ("site overlap", re.compile(r"^\[ERROR\s*\].*detect overlap at site")),
    ("row alignment", re.compile(r"^\[ERROR\s*\].*failed to align to row")),
)
DIVERGED = re.compile(r"diverg", re.IGNORECASE)
_PARAMS = re.compile(r"\bparameters = \{")


@dataclass
class LogReport:
    """What a DREAMPlace log says: the last wHPWL and overflow, and what went wrong (if anything)."""

    whpwl: float | None = None
    overflow: float | None = None
    iterations: int = 0
    illegal: list[str] = field(default_factory=list)  # "kind: line"
    diverged: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.illegal and not self.diverged


def _float(s: str) -> float:
    return float(s)


def parse_log(text: str) -> LogReport:
    """Scan a whole log (one pass over its lines)."""
    rep = LogReport()
    for line in text.splitlines():
        if _PARAMS.search(line):  # the parameters dump names keys, not events
            continue
        m = _ITER.search(line)
        w = _WHPWL.search(line)
        if w:
            rep.whpwl = _float(w.group(1))
            if rep.whpwl != rep.whpwl or rep.whpwl in (float("inf"), float("-inf")):
                rep.diverged.append(f"non-finite wHPWL: {line.strip()}")
        o = _OVERFLOW.search(line)
        if o and m:
            rep.overflow = _float(o.group(1))
            if rep.overflow != rep.overflow or rep.overflow in (float("inf"), float("-inf")):
                rep.diverged.append(f"non-finite overflow: {line.strip()}")
        if m:
            rep.iterations = max(rep.iterations, int(m.group(1)) + 1)
        if DIVERGED.search(line):
            rep.diverged.append(line.strip())
        for kind, rx in ILLEGAL:
            if rx.search(line):
                rep.illegal.append(f"{kind}: {line.strip()}")
                break
    return rep
