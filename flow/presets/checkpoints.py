"""The checkpoints an ablation preset needs (one per model switch), the commands that train them, and training.

A checkpoint is `<checkpoints>/<name>.pt`, trained by `macrodiff train --noise N --branches B` (the paper's
architecture, the ModelConfig defaults) on the preset's training data; training resumes from the file, so
`--train-steps` raised later continues it. Training runs the same command line this module prints.
"""

from __future__ import annotations

import shlex
import shutil
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from flow.errors import FlowError
from flow.presets.definitions import CHECKPOINTS, CheckpointSpec, Preset

DATASET_VARIANTS = 64  # synthetic designs built when the training data folder is missing


@dataclass
class CheckpointState:
    spec: CheckpointSpec
    path: Path
    step: int | None  # None: no file

    @property
    def present(self) -> bool:
        return self.step is not None


def needed(preset: Preset, columns: list[str]) -> list[CheckpointSpec]:
    """The checkpoints of the chosen columns, in column order, each once."""
    names = [preset.variant(c).checkpoint for c in columns]
    return [CHECKPOINTS[n] for n in dict.fromkeys(n for n in names if n)]


def checkpoint_path(folder: Path, spec: CheckpointSpec) -> Path:
    return Path(folder) / f"{spec.name}.pt"


def read_state(folder: Path, spec: CheckpointSpec) -> CheckpointState:
    """The checkpoint's trained step; a file trained with other switches is an error."""
    path = checkpoint_path(folder, spec)
    if not path.is_file():
        return CheckpointState(spec, path, None)
    import torch

    try:
        ck = torch.load(path, map_location="cpu", weights_only=True)
        model = ck["config"]["model"]
    except Exception as exc:  # any unreadable file is reported the same way
        raise FlowError(f"{path}: not a readable MacroDiff+ checkpoint ({type(exc).__name__}: {exc})") from None
    got = (model.get("noise"), model.get("branches"))
    if got != (spec.noise, spec.branches):
        raise FlowError(f"{path} was trained with --noise {got[0]} --branches {got[1]}; the preset needs "
                        f"--noise {spec.noise} --branches {spec.branches} there (move it, or pass --checkpoints)")
    return CheckpointState(spec, path, int(ck.get("step", 0)))


def dataset_command(data: Path) -> list[str]:
    return ["macrodiff", "dataset", "build", "--designs", "synthetic", "--variants", str(DATASET_VARIANTS),
            "--out", str(data)]


def train_command(state: CheckpointState, data: list[Path], steps: int, device: str | None) -> list[str]:
    cmd = ["macrodiff", "train"]
    for d in data:
        cmd += ["--data", str(d)]
    cmd += ["--out", str(state.path), "--steps", str(steps), "--noise", state.spec.noise,
            "--branches", state.spec.branches]
    return cmd + (["--device", device] if device else [])


def plan_commands(states: list[CheckpointState], data: list[Path], steps: int, device: str | None,
                  retrain: bool) -> list[list[str]]:
    """The commands that make every checkpoint (and the training data) the preset lacks: the missing ones,
    and with `retrain` those trained to fewer than `steps` steps (training resumes)."""
    todo = [s for s in states if not s.present or (retrain and s.step < steps)]
    cmds = [dataset_command(d) for d in data if todo and not d.is_dir()]
    return cmds + [train_command(s, data, steps, device) for s in todo]


def _argv(cmd: list[str]) -> list[str]:
    """`macrodiff ...` as this Python runs it (the console script when installed)."""
    exe = shutil.which("macrodiff")
    return [exe, *cmd[1:]] if exe else [sys.executable, "-c", "from macrodiff.cli import main; main()", *cmd[1:]]


def run_commands(cmds: list[list[str]], echo: Callable[[str], None]) -> None:
    for cmd in cmds:
        echo(f"$ {shlex.join(cmd)}")
        Path(cmd[cmd.index("--out") + 1]).parent.mkdir(parents=True, exist_ok=True)
        done = subprocess.run(_argv(cmd), stdout=sys.stderr, stderr=subprocess.STDOUT)
        if done.returncode != 0:
            raise FlowError(f"training step failed (exit {done.returncode}): {shlex.join(cmd)}")


def ensure_checkpoints(specs: list[CheckpointSpec], folder: Path, data: list[Path], steps: int,
                       device: str | None, train: bool, echo: Callable[[str], None]) -> list[CheckpointState]:
    """Every checkpoint present (trained to `steps` when `train`), or a FlowError listing the commands."""
    states = [read_state(folder, s) for s in specs]
    cmds = plan_commands(states, data, steps, device, retrain=train)
    if cmds and not train:
        lines = "\n".join(f"  {shlex.join(c)}" for c in cmds)
        missing = ", ".join(str(s.path) for s in states if not s.present)
        raise FlowError(f"missing checkpoints: {missing}. Train them with `flow paper ... --train` "
                        f"(--train-steps {steps}), or run:\n{lines}")
    if cmds:
        run_commands(cmds, echo)
        states = [read_state(folder, s) for s in specs]
    return states
