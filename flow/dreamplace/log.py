"""Reading DREAMPlace's log, in the formats of DREAMPlace 4.x (checked against the stored upstream source;
see third_party/dreamplace/README.md for the file each format comes from).

Two kinds of lines share stdout:

- Python `logging` lines, `[LEVEL  ] DREAMPlace - message` (Placer.py sets the format
  `[%(levelname)-7s] %(name)s - %(message)s` and names the root logger `DREAMPlace`);
- C++ lines of its ops, `[INFO   ] message`, `[WARNING] message`, `[ERROR  ] message`, `[DEBUG  ] message`
  (no `DREAMPlace -`), and `[ASSERT ] file:line: function: Assertion `expr' failed...` on stderr before an
  abort. C stdio buffers these when stdout is a pipe, so their order relative to the Python lines is NOT
  reliable: the parser never attributes a C++ line to the Python step around it.

What the parser reads:

- iteration metrics (EvalMetrics.__str__): `iteration %4d, (%4d, %2d, %2d), Obj %.6E, DensityWeight %.6E,
  wHPWL %.6E, Overflow %.6E, MaxDensity %.3E, gamma %.6E, time %.3fms` in global placement, and
  `iteration %4d, wHPWL %.6E, time %.3fms` after legalization / detailed placement. `%E` prints NaN and inf as
  `NAN` / `INF`. The last wHPWL is the final one.
- the legality verdicts, which are Python lines and decide:
  * `legality check failed in greedy legalization, return illegal results after greedy legalization.`
    (or, with fence regions, `legality check failed in greedy legalization`): the result is illegal;
  * `<step> legal flag = %d` for `ABCDPlace input`, `K-Reorder`, `Independent set matching`, `Global swap`
    (detailed placement checks each step and returns the last result as it is when a flag is 0): a 0 is an
    illegal result;
  * `legality check failed in abacus legalization, return legal results after greedy legalization.`: Abacus
    failed and DREAMPlace went on with the (legal) greedy result: NOT a failure, recorded in `notes`.
- the macro legalizer (C++): `[ERROR  ] Macro legality check FAILED` and `[ERROR  ] macro %d (...) var %d
  overlaps with macro %d (...) var %d, fixed: %d` come from its final check: illegal. The same overlap line at
  `[WARNING]` comes from an intermediate fast check that a later round may repair: recorded, not a failure.
- the C++ legality check (`[ERROR  ] row %d (...), overlap node %d (...) with node %d (...) site (...), gap
  %g`, `... failed to align to row ...`, `... out of fence region ...`, `[DEBUG  ] node %d (...) out of
  boundary`): printed for whichever check failed, including the Abacus check whose result is then discarded,
  so they are kept as `check_errors` (evidence quoted in a failure message), not a verdict by themselves.
- divergence: a NaN/inf wHPWL or overflow in an iteration line: a failure.
- roll-back (`rolled_back`, NOT a failure): `possible DIVERGENCE detected, roll back to the best position
  recorded` (ERROR) is DREAMPlace's own early stop (NonLinearPlace.py): its divergence check fired while the
  overflow was between 1.1x and 4x stop_overflow, so it restores its best iterate, ends global placement and
  goes on to legalization and detailed placement as after any other run. The `Divergence detected: ...`
  warnings are that check's reasons; without the roll-back line (the overflow outside that band) nothing
  happens and placement goes on, so they are notes.
- steps seen: `Start legalization` / `legalization takes %.3f seconds`, `Start ABCDPlace for refinement` /
  `detailed placement takes ...` (so the adapter can tell a log that never reached legalization).
- fatal lines kept for messages: `CANNOT enable GPU without CUDA compiled` (an AssertionError of a CPU-only
  build given gpu 1), `[ASSERT ]` lines, `unable to open ... for write` (the result file could not be written;
  DREAMPlace still exits 0), `One input parameters in json format in required` (wrong argv; exits 0).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

_NUM = r"([-+]?(?:\d+\.?\d*(?:[eE][-+]?\d+)?|\.\d+(?:[eE][-+]?\d+)?|nan|inf))"
_WHPWL = re.compile(r"\bwHPWL\s+" + _NUM, re.IGNORECASE)
_OVERFLOW = re.compile(r"\bOverflow\s+" + _NUM, re.IGNORECASE)
_ITER = re.compile(r"\biteration\s+(\d+)\b")

_GREEDY_FAILED = re.compile(r"legality check failed in greedy legalization")
_ABACUS_FELL_BACK = re.compile(r"legality check failed in abacus legalization")
_LEGAL_FLAG = re.compile(r"^(.*?)\blegal flag = (-?\d+)\b")
_MACRO_CHECK_FAILED = re.compile(r"Macro legality check FAILED")
_MACRO_OVERLAP = re.compile(r"\bmacro \d+ \(.*\)\s*(?:var \d+ )?overlaps with macro \d+")
_LEVEL = re.compile(r"^\[(INFO|WARNING|ERROR|DEBUG|ASSERT)\s*\]")
_CHECK_ERRORS = (
    re.compile(r"\brow \d+ \(.*\), overlap node \d+"),
    re.compile(r"\boverlap node \d+ \(.*\) with node \d+"),
    re.compile(r"\bfailed to align to row\b"),
    re.compile(r"\bout of fence region\b"),
    re.compile(r"\bnode \d+ \(.*\) out of boundary\b"),
    re.compile(r"\bdetect overlap at site\b"),
)
_ROLLBACK = re.compile(r"possible DIVERGENCE detected, roll back to the best position", re.IGNORECASE)
_DIVERGENCE_CHECK = re.compile(r"\bDivergence detected:", re.IGNORECASE)
_LEGALIZE = re.compile(r"\bStart legalization\b|\blegalization takes [\d.]+ seconds")
_DETAILED = re.compile(r"\bStart ABCDPlace for refinement\b|\bdetailed placement takes [\d.]+ seconds")
_FATAL = (
    re.compile(r"CANNOT enable GPU without CUDA compiled"),
    re.compile(r"^\[ASSERT\s*\]"),
    re.compile(r"unable to open .* for write"),
    re.compile(r"One input parameters in json format in required"),
)
_PARAMS = re.compile(r"\bparameters = \{")


@dataclass
class LogReport:
    """What a DREAMPlace log says: the last wHPWL and overflow, the verdicts, and what went wrong."""

    whpwl: float | None = None
    overflow: float | None = None
    iterations: int = 0
    illegal: list[str] = field(default_factory=list)  # "kind: line", each a verdict of an illegal result
    diverged: list[str] = field(default_factory=list)  # non-finite values: a failure
    rolled_back: list[str] = field(default_factory=list)  # DREAMPlace's early stop to its best iterate
    legal_flags: list[tuple[str, int]] = field(default_factory=list)  # (detailed-placement step, flag)
    check_errors: list[str] = field(default_factory=list)  # C++ legality-check lines (evidence only)
    notes: list[str] = field(default_factory=list)  # non-fatal: Abacus fallback, intermediate macro overlaps
    fatal: list[str] = field(default_factory=list)  # lines that explain a crash or a missing result
    legalized: bool = False
    detailed: bool = False

    @property
    def ok(self) -> bool:
        return not self.illegal and not self.diverged

    @property
    def illegal_kinds(self) -> list[str]:
        """The distinct kinds of illegal verdicts, in order of first appearance."""
        return list(dict.fromkeys(s.split(":", 1)[0] for s in self.illegal))


def _float(s: str) -> float:
    return float(s)


def _finite(v: float) -> bool:
    return math.isfinite(v)


def parse_log(text: str) -> LogReport:
    """Scan a whole log (one pass over its lines)."""
    rep = LogReport()
    for raw in text.splitlines():
        line = raw.strip()
        if not line or _PARAMS.search(line):  # the parameters dump names keys, not events
            continue
        level = _LEVEL.match(line)
        m = _ITER.search(line)
        w = _WHPWL.search(line)
        if w:
            rep.whpwl = _float(w.group(1))
            if not _finite(rep.whpwl):
                rep.diverged.append(f"non-finite wHPWL: {line}")
        o = _OVERFLOW.search(line)
        if o and m:
            rep.overflow = _float(o.group(1))
            if not _finite(rep.overflow):
                rep.diverged.append(f"non-finite overflow: {line}")
        if m:
            rep.iterations = max(rep.iterations, int(m.group(1)) + 1)
        if _ROLLBACK.search(line):
            rep.rolled_back.append(line)
        elif _DIVERGENCE_CHECK.search(line):
            rep.notes.append(line)
        if _LEGALIZE.search(line):
            rep.legalized = True
        if _DETAILED.search(line):
            rep.detailed = True
        if _GREEDY_FAILED.search(line):
            rep.illegal.append(f"greedy legalization failed: {line}")
        elif _ABACUS_FELL_BACK.search(line):
            rep.notes.append(f"Abacus result illegal, DREAMPlace kept the greedy one: {line}")
        f = _LEGAL_FLAG.search(line)
        if f:
            step = f.group(1).rsplit(" - ", 1)[-1].rsplit("] ", 1)[-1].strip()
            flag = int(f.group(2))
            rep.legal_flags.append((step, flag))
            if flag == 0:
                rep.illegal.append(f"legal flag 0: {line}")
        if _MACRO_CHECK_FAILED.search(line):
            rep.illegal.append(f"macro legalization failed: {line}")
        elif _MACRO_OVERLAP.search(line):
            if level and level.group(1) == "WARNING":
                rep.notes.append(f"intermediate macro overlap: {line}")
            else:
                rep.illegal.append(f"macro overlap: {line}")
        elif any(rx.search(line) for rx in _CHECK_ERRORS):
            rep.check_errors.append(line)
        if any(rx.search(line) for rx in _FATAL):
            rep.fatal.append(line)
    return rep
