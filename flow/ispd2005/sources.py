"""Where the ISPD2005 contest archives live, and what can be checked about them.

The contest site (ispd.cc, contests/05/ispd05-contest) serves adaptec1 and adaptec3 at the contest
folder and the other six under `benchmarks/`. No official sizes or checksums are published, so none
are claimed here: a download is checked for truncation (Content-Length), its gzip/tar integrity and
the Bookshelf files its `.aux` names, and each design's terminal count against the paper's MMS counts
(macros + I/O pads = terminals: flow/data/paper_benchmark_stats.csv); `--sha256 FILE` adds checksums
of the user's own.
"""

from __future__ import annotations

from flow.errors import FlowError

BASE_URL = "https://www.ispd.cc/contests/05/ispd05-contest"
DESIGNS = ("adaptec1", "adaptec2", "adaptec3", "adaptec4", "bigblue1", "bigblue2", "bigblue3", "bigblue4")
AT_CONTEST_FOLDER = frozenset({"adaptec1", "adaptec3"})  # the two sample designs, released first
BOOKSHELF = ("nodes", "nets", "wts", "pl", "scl")


def archive_name(design: str) -> str:
    return f"{design}.tar.gz"


def archive_url(design: str, base_url: str = BASE_URL) -> str:
    """The public address of a design's archive (`--base-url` replaces the contest folder)."""
    if design not in DESIGNS:
        raise FlowError(f"unknown ISPD2005 design {design!r} (known: {', '.join(DESIGNS)})")
    sub = "" if design in AT_CONTEST_FOLDER else "benchmarks/"
    return f"{base_url.rstrip('/')}/{sub}{archive_name(design)}"


def expected_terminals(design: str) -> int | None:
    """Terminals of the contest design: the paper's MMS macros + I/O pads (None if not listed)."""
    from flow.ispd2005.mms import paper_counts

    counts = paper_counts(design)
    return None if counts is None else counts[0] + counts[1]
