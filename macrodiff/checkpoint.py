"""Checkpoint files: load one (model and scheduler rebuilt from its config, weights checked) and
export a small inference copy. A checkpoint holds only tensors and plain values and is read with
``torch.load(weights_only=True)`` (:func:`macrodiff.files.safe_load`)."""

from __future__ import annotations

from pathlib import Path

import torch

from macrodiff.errors import CheckpointError, MacroDiffError
from macrodiff.files import atomic_save, safe_load
from macrodiff.model import MacroDiffModel
from macrodiff.scheduler import DDIMScheduler

FORMAT = "macrodiff-ckpt-1"


def load_checkpoint(path: Path, device: str | torch.device = "cpu", use_ema: bool = True
                    ) -> tuple[MacroDiffModel, DDIMScheduler, dict]:
    """(model in eval mode, scheduler, the raw checkpoint dict) from a checkpoint file."""
    path = Path(path)
    if not path.exists():
        raise CheckpointError(f"{path}: checkpoint not found")
    try:
        ck = safe_load(path, "checkpoint")
    except MacroDiffError as exc:
        raise CheckpointError(str(exc)) from None
    if not isinstance(ck, dict) or ck.get("format") != FORMAT or "config" not in ck:
        raise CheckpointError(f"{path}: not a {FORMAT} checkpoint (no config inside)")
    model = MacroDiffModel.from_config(ck["config"]["model"])
    # an exported checkpoint has only the EMA weights: training resumes from them
    state = ck.get("ema") if (use_ema or ck.get("model") is None) and ck.get("ema") is not None else ck["model"]
    state = {k: v.float() for k, v in state.items()}
    try:
        model.load_state_dict(state)
    except RuntimeError as exc:
        raise CheckpointError(f"{path}: weights do not match the config: {exc}") from None
    sched = DDIMScheduler.from_config(ck["config"]["scheduler"])
    return model.to(device).eval(), sched, ck


def export_checkpoint(src: Path, dst: Path, half: bool = True) -> Path:
    """A small inference checkpoint: config + EMA weights (fp16 if ``half``) + training summary."""
    _, _, ck = load_checkpoint(src)
    w = ck.get("ema") or ck["model"]
    out = {"format": FORMAT, "config": ck["config"], "ema": {k: v.half() if half else v for k, v in w.items()},
           "model": None, "step": ck["step"], "losses": ck["losses"], "info": ck.get("info", {})}
    atomic_save(out, Path(dst))
    return Path(dst)


def default_device(device: str | None = None) -> torch.device:
    """The device to load onto (:func:`flow.device.resolve_device`), its error a MacroDiffError."""
    from flow.device import resolve_device
    from flow.errors import FlowError

    try:
        return resolve_device(device)
    except FlowError as exc:
        raise MacroDiffError(str(exc)) from None
