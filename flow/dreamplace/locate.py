"""Where DREAMPlace is installed: $DREAMPLACE_ROOT or third_party/dreamplace/install."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

# the upstream revision the adapter's params keys and log formats were taken from (DREAMPlace 4.x)
UPSTREAM_REPO = "https://github.com/limbo018/DREAMPlace"
UPSTREAM_COMMIT = "37214b40fe38"

REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_INSTALL = REPO_ROOT / "third_party" / "dreamplace" / "install"


def is_install(root: Path) -> bool:
    """A DREAMPlace install root holds `dreamplace/Placer.py`."""
    return (Path(root) / "dreamplace" / "Placer.py").is_file()


def find_dreamplace(root: str | Path | None = None) -> Path | None:
    """The install root: `root` if given, else $DREAMPLACE_ROOT, else third_party/dreamplace/install;
    None when the chosen folder holds no `dreamplace/Placer.py`."""
    if root is not None:
        cand = Path(root)
    elif os.environ.get("DREAMPLACE_ROOT"):
        cand = Path(os.environ["DREAMPLACE_ROOT"])
    else:
        cand = DEFAULT_INSTALL
    cand = cand.expanduser()
    return cand.resolve() if is_install(cand) else None


def dreamplace_version(root: Path) -> str:
    """A version string for the install: its git commit if it is a checkout, a VERSION file, or
    'unknown' (the adapter targets upstream commit UPSTREAM_COMMIT)."""
    root = Path(root)
    for f in (root / "VERSION", root / "dreamplace" / "VERSION"):
        if f.is_file():
            return f.read_text().strip().splitlines()[0] if f.read_text().strip() else "unknown"
    for d in (root, root.parent):
        if (d / ".git").exists():
            try:
                out = subprocess.run(
                    ["git", "-C", str(d), "rev-parse", "--short=12", "HEAD"],
                    capture_output=True, text=True, timeout=10, check=False,
                )
                if out.returncode == 0 and out.stdout.strip():
                    return f"git {out.stdout.strip()}"
            except (OSError, subprocess.SubprocessError):
                pass
    return "unknown"
