"""A tiny hand-written Bookshelf design exercising every syntax variant, for reader tests."""

from __future__ import annotations

from pathlib import Path

NODES = """UCLA nodes 1.0
# a comment line
NumNodes : 6
NumTerminals : 2
  a   4  12
  b   2  12   # trailing comment
  m1  20 36
  m2  16 24
  p1  0  0  terminal
  p2  2  2  terminal_NI
"""

NETS = """UCLA nets 1.0

NumNets : 3
NumPins : 7
NetDegree : 3  n0
  a I : 1.5 -2
  b O : -1e-1 0
  m1 B : 5 1.77636e-15
NetDegree : 2
  m1 O
  p1 I
NetDegree : 2  n2
  m2 B : -3 4
  p2 I
"""

PL = """UCLA pl 1.0

a    10   12  : N
b    20   12  : FS
m1   40    0  : E
m2   80   24  : N /FIXED
p1   -5   30  : N
p2  100   40  : N /FIXED_NI
"""

SCL = """UCLA scl 1.0
NumRows : 4
"""
for i in range(4):
    SCL += f"""CoreRow Horizontal
 Coordinate   : {12 * i}
 Height       : 12
 Sitewidth    : 1
 Sitespacing  : 1
 Siteorient   : {"FS" if i % 2 else "N"}
 Sitesymmetry : Y
 SubrowOrigin : 0 Numsites : 120
End
"""

WTS = """UCLA wts 1.0
n0 2
n2 0.5
"""

AUX = "RowBasedPlacement : tiny.nodes tiny.nets tiny.wts tiny.pl tiny.scl\n"


def write_tiny(folder: Path, **override: str) -> Path:
    """Write the tiny design (any file's text may be overridden, or None to omit it); returns the .aux."""
    files = {"aux": AUX, "nodes": NODES, "nets": NETS, "pl": PL, "scl": SCL, "wts": WTS}
    files.update(override)
    folder.mkdir(parents=True, exist_ok=True)
    for ext, text in files.items():
        if text is not None:
            (folder / f"tiny.{ext}").write_text(text)
    return folder / "tiny.aux"
