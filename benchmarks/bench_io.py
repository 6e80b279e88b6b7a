#!/usr/bin/env python
"""Bookshelf I/O benchmark: the same code as `flow bench --suite io` (see flow/commands/bench.py).

    python benchmarks/bench_io.py [--large] [--work runs/bench] [--repeat 3]
"""

from __future__ import annotations

import sys

from flow.commands.bench import bench

if __name__ == "__main__":
    sys.exit(bench.main(args=["--suite", "io", *sys.argv[1:]], prog_name="bench_io.py", standalone_mode=True))
