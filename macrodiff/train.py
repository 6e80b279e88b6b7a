"""Training: epsilon-prediction MSE on noised reference placements (AdamW, EMA), resumable checkpoints.

A checkpoint is one ``.pt`` holding ``config`` (model + scheduler + training JSON-able dicts), the
weights (``model`` and ``ema``), the optimizer state, the step and the loss history; a PNG of the
loss curve is written beside it. ``macrodiff.checkpoint.load_checkpoint`` rebuilds model and scheduler from the config.
"""

from __future__ import annotations

import copy
import json
import random
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch_geometric.data import HeteroData

from macrodiff.checkpoint import FORMAT, default_device, load_checkpoint
from macrodiff.dataset import load_dataset
from macrodiff.errors import MacroDiffError
from macrodiff.files import atomic_save
from macrodiff.graph import C2N, N2C, collate, graph_index
from macrodiff.model import MacroDiffModel, ModelConfig
from macrodiff.scheduler import DDIMScheduler, SchedulerConfig


@dataclass
class TrainConfig:
    steps: int = 2000
    batch_size: int = 4
    lr: float = 1e-3
    weight_decay: float = 0.01
    ema_decay: float = 0.995
    grad_clip: float = 1.0
    flip_augment: bool = True
    save_every: int = 100
    log_every: int = 20
    seed: int = 0
    max_minutes: float | None = None
    holdout: str | None = None  # a design (name or .aux) sampled every eval_every steps, never trained on
    eval_every: int = 500
    benchmarks: str | None = None


def flip(g: HeteroData, fx: bool, fy: bool) -> HeteroData:
    """A mirrored copy of a graph (positions and pin offsets), a free augmentation."""
    if not (fx or fy):
        return g
    g = copy.copy(g)
    s = torch.tensor([-1.0 if fx else 1.0, -1.0 if fy else 1.0])
    g["cell"].pos = g["cell"].pos * s
    g[C2N].edge_attr = g[C2N].edge_attr * s
    g[N2C].edge_attr = g[N2C].edge_attr * s
    return g


def diffusion_loss(model: MacroDiffModel, sched: DDIMScheduler, batch: HeteroData,
                   generator: torch.Generator | None = None) -> torch.Tensor:
    """MSE between the true and predicted noise on the movable macros of a batch."""
    c = batch["cell"]
    mov = c.movable
    x0 = c.pos[mov]
    gb = graph_index(batch, "cell")[mov]
    nb = int(gb.max()) + 1
    dev = x0.device
    t = torch.randint(0, sched.config.num_train_timesteps, (nb,), generator=generator).to(dev)
    noise = torch.randn(x0.shape, generator=generator).to(dev)
    x_t = sched.add_noise(x0, noise, t[gb])
    eps = model(batch, x_t, t)
    return torch.nn.functional.mse_loss(eps, noise)


def ema_update(ema: MacroDiffModel, model: MacroDiffModel, decay: float) -> None:
    with torch.no_grad():
        for pe, pm in zip(ema.parameters(), model.parameters(), strict=True):
            pe.lerp_(pm, 1.0 - decay)


def save_loss_plot(losses: list[float], path: Path, eval_csv: Path | None = None) -> None:
    """The loss curve, and beside it the held-out sample quality against steps when ``eval_csv`` exists."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    held = None
    if eval_csv is not None and Path(eval_csv).exists():
        import pandas as pd

        held = pd.read_csv(eval_csv)
    fig, axes = plt.subplots(1, 2 if held is not None else 1, figsize=(11 if held is not None else 6, 3.5))
    ax = axes[0] if held is not None else axes
    if held is not None:
        bx = axes[1]
        bx.plot(held.step, held.unguided_macro_hpwl, "o-", label="unguided sample")
        bx.plot(held.step, held.guided_macro_hpwl, "s-", label="guided sample (cells)")
        bx.axhline(float(held.initial_macro_hpwl.iloc[0]), color="k", ls="--", lw=1, label="design's .pl")
        bx.set_xlabel("step")
        bx.set_ylabel("macro-level HPWL")
        bx.set_title(f"held out: {held.design.iloc[0]}")
        bx.legend(fontsize=8)
    y = np.asarray(losses, dtype=float)
    ax.plot(y, lw=0.5, alpha=0.4, label="batch loss")
    if len(y) >= 20:
        k = max(len(y) // 50, 10)
        ax.plot(np.arange(k - 1, len(y)), np.convolve(y, np.ones(k) / k, mode="valid"), lw=1.5, label=f"mean of {k}")
    ax.set_xlabel("step")
    ax.set_ylabel("eps MSE")
    ax.set_yscale("log")
    ax.legend()
    fig.tight_layout()
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    tmp.replace(path)


def holdout_eval(model: MacroDiffModel, sched: DDIMScheduler, design, step: int, seed: int = 0) -> dict:
    """Sample quality of the held-out design: macro-level HPWL of the unguided sample and of the
    sample with the default (cell-aware) guidance, with the design's own .pl beside them."""
    from flow.metrics import macro_hpwl
    from macrodiff.guidance import DEFAULT_MODE
    from macrodiff.sampler import MacroDiffPipeline, macro_overlap_pct

    t0 = time.perf_counter()
    model.eval()
    pipe = MacroDiffPipeline(model, sched)
    unguided = pipe.sample(design, seed=seed, guidance="none", proxy="none", record_path=False).placement
    guided = pipe.sample(design, seed=seed, guidance=DEFAULT_MODE, proxy="none", record_path=False).placement
    return {"step": step, "design": design.name, "unguided_macro_hpwl": macro_hpwl(design, unguided),
            "guided_macro_hpwl": macro_hpwl(design, guided), "guided_overlap_pct": macro_overlap_pct(design, guided),
            "initial_macro_hpwl": macro_hpwl(design), "seconds": round(time.perf_counter() - t0, 2)}


def append_csv(path: Path, row: dict) -> None:
    import csv

    new = not path.exists()
    with open(path, "a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(row))
        if new:
            w.writeheader()
        w.writerow(row)


def train(data_dir: Path | list[Path], out: Path, *, model_config: ModelConfig | None = None,
          sched_config: SchedulerConfig | None = None, config: TrainConfig | None = None,
          device: str | None = None, log=print) -> dict:
    """Train (or resume when ``out`` exists) until ``config.steps``; returns a summary."""
    cfg = config or TrainConfig()
    out = Path(out)
    dev = default_device(device)
    dirs = data_dir if isinstance(data_dir, list | tuple) else [data_dir]
    graphs = [g for d in dirs for g in load_dataset(Path(d))]
    random.seed(cfg.seed)
    torch.manual_seed(cfg.seed)
    if out.exists():
        model, sched, ck = load_checkpoint(out, dev, use_ema=False)
        ema = MacroDiffModel.from_config(ck["config"]["model"]).to(dev)
        ema.load_state_dict({k: v.float() for k, v in (ck.get("ema") or ck["model"]).items()})
        step, losses, info = ck["step"], list(ck["losses"]), ck.get("info", {})
        opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
        if ck.get("optimizer"):
            opt.load_state_dict(ck["optimizer"])
            for group in opt.param_groups:  # the learning rate of this run wins (fine-tuning)
                group["lr"] = cfg.lr
        log(f"resuming {out} at step {step}")
    else:
        model = MacroDiffModel(model_config or ModelConfig()).to(dev)
        sched = DDIMScheduler(sched_config or SchedulerConfig())
        ema = copy.deepcopy(model)
        opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
        step, losses, info = 0, [], {"elapsed_s": 0.0}
    model.train()
    ema.eval()
    info.update({"graphs": len(graphs), "data": [str(d) for d in dirs],
                 "designs": sorted({g.name.split("_rw")[0] for g in graphs}),
                 "parameters": model.num_parameters(), "device": str(dev), "train": asdict(cfg)})
    t_start = time.perf_counter()
    elapsed0 = float(info.get("elapsed_s", 0.0))
    gen = torch.Generator().manual_seed(cfg.seed + step)

    def save() -> None:
        info["elapsed_s"] = round(elapsed0 + time.perf_counter() - t_start, 1)
        ck = {"format": FORMAT,
              "config": {"model": model.config.to_dict(), "scheduler": sched.config.to_dict(), "train": asdict(cfg)},
              "model": model.state_dict(), "ema": ema.state_dict(), "optimizer": opt.state_dict(),
              "step": step, "losses": losses, "info": info}
        atomic_save(ck, out)
        save_loss_plot(losses, out.with_suffix(".loss.png"), out.with_suffix(".eval.csv"))
        out.with_suffix(".json").write_text(json.dumps({k: v for k, v in info.items()}, indent=1, default=str))

    holdout = None
    if cfg.holdout:
        from flow.bookshelf.locate import load_design

        holdout = load_design(cfg.holdout, cfg.benchmarks)
        if holdout.name in info["designs"]:
            raise MacroDiffError(f"held-out design {holdout.name} is in the training data")
    eval_csv = out.with_suffix(".eval.csv")

    def evaluate() -> None:
        row = holdout_eval(ema, sched, holdout, step)
        append_csv(eval_csv, row)
        log(f"held-out {row['design']} at step {step}: macro HPWL unguided {row['unguided_macro_hpwl']:.4g}, "
            f"guided {row['guided_macro_hpwl']:.4g} (.pl {row['initial_macro_hpwl']:.4g})")

    if holdout is not None and not eval_csv.exists():
        evaluate()
    while step < cfg.steps:
        picks = random.sample(range(len(graphs)), min(cfg.batch_size, len(graphs)))
        gs = [flip(graphs[i], cfg.flip_augment and random.random() < 0.5, cfg.flip_augment and random.random() < 0.5)
              for i in picks]
        batch = collate(gs).to(dev)
        loss = diffusion_loss(model, sched, batch, gen)
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
        opt.step()
        ema_update(ema, model, cfg.ema_decay if step > 50 else 0.0)
        losses.append(float(loss.detach()))
        step += 1
        if step % cfg.log_every == 0:
            log(f"step {step} loss {np.mean(losses[-cfg.log_every:]):.4f} "
                f"({time.perf_counter() - t_start:.0f}s)")
        if step % cfg.save_every == 0:
            save()
        if holdout is not None and step % cfg.eval_every == 0:
            evaluate()
        if cfg.max_minutes is not None and time.perf_counter() - t_start > 60 * cfg.max_minutes:
            log(f"time limit {cfg.max_minutes} min reached at step {step}")
            break
    save()
    return {"step": step, "final_loss": float(np.mean(losses[-50:])) if losses else None, **info}
