"""One progress view for a grid of seeds: done / running / failed and the ETA (a tqdm bar on stderr)."""

from __future__ import annotations

import sys

from tqdm import tqdm


class GridProgress:
    """The bar counts finished seeds (ok or failed) against the grid; its postfix says how many are
    done (ok), running and failed; tqdm's ETA comes from the rate of finished seeds."""

    def __init__(self, total: int, enabled: bool = True) -> None:
        self.bar = tqdm(total=total, disable=not enabled, desc="seeds", unit="seed", file=sys.stderr,
                        dynamic_ncols=True)
        self.ok = 0
        self.failed = 0
        self.running = 0
        self._show()

    def set_running(self, running: int) -> None:
        if running != self.running:
            self.running = running
            self._show()

    def finished(self, ok: bool) -> None:
        if ok:
            self.ok += 1
        else:
            self.failed += 1
        self.running = max(self.running - 1, 0)
        self.bar.update()
        self._show()

    def write(self, text: str) -> None:
        """A line above the bar (or plainly on stderr when the bar is off)."""
        if self.bar.disable:
            print(text, file=sys.stderr, flush=True)
        else:
            tqdm.write(text, file=sys.stderr)

    def close(self) -> None:
        self.bar.close()

    def _show(self) -> None:
        self.bar.set_postfix_str(f"done {self.ok}, running {self.running}, failed {self.failed}")

    def __enter__(self) -> GridProgress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
