"""The paper's experiments as presets: which designs, which methods (or method variants), seeds and metrics.

A preset's columns are `Variant`s: a flow method with its options (and a checkpoint where the variant needs its
own), shown under a label; `paper` names the paper's figure for the same configuration, where it has one.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from flow.errors import FlowError

ISPD2005 = ("adaptec1", "adaptec2", "adaptec3", "adaptec4", "bigblue1", "bigblue2", "bigblue3", "bigblue4")
# ChipDiffusion's published placements, one file per design (ICCAD04 only: see ../shared/baselines)
CHIPDIFFUSION = "pl:{baselines}/chipdiffusion-iccad04/{design}.macros.pl"
METRICS = ("hpwl", "displacement", "sample_seconds")


@dataclass(frozen=True)
class Variant:
    """One column: `method` run with `options` (None: a column of the paper's figures only)."""

    column: str
    method: str | None = None  # a flow method, or a pl: template with {baselines} and {design}
    tag: str | None = None  # runs/<design>/<method>@<tag>/ (None: the method's own folder)
    options: dict = field(default_factory=dict)  # method options (guidance, steps, guidance_steps, ...)
    checkpoint: str | None = None  # a CHECKPOINTS name: ckpt = <checkpoints>/<name>.pt
    seeds: int | None = None  # at most this many seeds (DREAMPlace: one run, as in the paper)
    paper: str | None = None  # the paper's name for this configuration in its table
    reference: bool = False  # the row the Degr. (%) columns compare against
    note: str = ""

    @property
    def runs(self) -> bool:
        return self.method is not None

    def run_method(self, design: str, baselines: str | None) -> str | None:
        """The method string the runner gets for `design` (None: nothing to run)."""
        if self.method is None:
            return None
        if "{" in self.method:
            return self.method.format(design=design, baselines=baselines or "<no baselines folder>")
        return f"{self.method}@{self.tag}" if self.tag else self.method


@dataclass(frozen=True)
class CheckpointSpec:
    """A checkpoint trained with the model's ablation switches (`macrodiff train --noise --branches`)."""

    name: str
    noise: str
    branches: str
    what: str


CHECKPOINTS = {c.name: c for c in (
    CheckpointSpec("full", "full", "full", "MacroDiff+ as the paper: both noise terms, both branches"),
    CheckpointSpec("noise-cell", "cell", "full", "w/o net-centric noise (eps_cell only)"),
    CheckpointSpec("noise-net", "net", "full", "w/o cell noise (eps_net only)"),
    CheckpointSpec("branches-gnn", "full", "gnn", "w/o Transformer (Hetero GNN only)"),
    CheckpointSpec("branches-transformer", "cell", "transformer", "w/o Hetero GNN (Transformer only; eps_cell)"),
)}


@dataclass(frozen=True)
class Preset:
    name: str
    title: str
    paper_table: str  # which of the paper's tables it reproduces
    paper_source: str  # flow.presets.paper: table1 | architecture | guidance | runtime
    designs: tuple[str, ...]
    variants: tuple[Variant, ...]
    metrics: tuple[str, ...]
    seeds: int = 10
    description: str = ""

    def variant(self, column: str) -> Variant:
        for v in self.variants:
            if v.column == column:
                return v
        raise FlowError(f"preset {self.name}: no column {column!r} (columns: {', '.join(self.columns())})")

    def columns(self) -> list[str]:
        return [v.column for v in self.variants]

    def reference(self) -> Variant | None:
        return next((v for v in self.variants if v.reference), None)

    def with_metrics(self, wanted: tuple[str, ...]) -> Preset:
        """The preset with flow table's extra metrics (`congestion`) of `wanted` after its own; `hpwl` in
        `wanted` stands for the preset's own metrics, which it always keeps."""
        extra = tuple(m for m in wanted if m != "hpwl" and m not in self.metrics)
        return replace(self, metrics=self.metrics + extra) if extra else self


PAPER_MODEL = "macrodiff-paper"  # the paper's architecture and guidance (checkpoints/paper.pt)

TABLE1 = Preset(
    "table1", "Final HPWL after the full flow (the paper's Table 1)", "Table 1", "table1", ISPD2005,
    (Variant("DREAMPlace", "dreamplace-mixed", seeds=1, paper="DREAMPlace",
             note="one mixed-size run (macros and cells together), as the paper's DREAMPlace column"),
     Variant("MaskPlace", paper="MaskPlace", note="not run here (no MaskPlace in the flow): the paper's figures only"),
     Variant("WireMask-BBO", paper="WireMask-BBO", note="not run here: the paper's figures only"),
     Variant("ChipDiffusion", CHIPDIFFUSION, paper="ChipDiffusion",
             note="ChipDiffusion's published placements (`pl:`), where the baselines folder has one for the design"),
     Variant("MacroDiff+", PAPER_MODEL, paper="MacroDiff+",
             note="the paper's configuration: its architecture (checkpoints/paper.pt) and guidance (`full`)"),
     Variant("MacroDiff+ cell-aware", "macrodiff",
             note="the product: checkpoints/default.pt with cell-aware guidance (`cells`); not in the paper")),
    ("hpwl",), description="every method's macros legalized, cells placed, final HPWL; 10 seeds as the paper")


def _model_variant(column: str, ckpt: str, paper: str | None, reference: bool = False) -> Variant:
    spec = CHECKPOINTS[ckpt]
    return Variant(column, PAPER_MODEL, tag=f"ckpt-{ckpt}", checkpoint=ckpt, paper=paper, reference=reference,
                   note=f"checkpoint {ckpt}.pt (--noise {spec.noise} --branches {spec.branches}): {spec.what}")


ABLATION_NOISE = Preset(
    "ablation-noise", "Ablation: noise formulation (the paper's Table 2, noise row)", "Table 2", "architecture",
    ("bigblue3",),
    (_model_variant("MacroDiff+", "full", "MacroDiff+", reference=True),
     _model_variant("w/o eps_net", "noise-cell", "w/o net-centric noise"),
     _model_variant("w/o eps_cell", "noise-net", None)),
    ("displacement", "hpwl"),
    description="one checkpoint per noise switch, trained alike; the paper's guidance (`full`)")

ABLATION_BRANCHES = Preset(
    "ablation-branches", "Ablation: dual-branch architecture (the paper's Table 2, branch rows)", "Table 2",
    "architecture", ("bigblue3",),
    (_model_variant("MacroDiff+", "full", "MacroDiff+", reference=True),
     _model_variant("w/o Hetero GNN", "branches-transformer", "w/o Hetero GNN"),
     _model_variant("w/o Transformer", "branches-gnn", "w/o Transformer")),
    ("displacement", "hpwl"),
    description="one checkpoint per branch switch, trained alike; the paper's guidance (`full`)")

ABLATION_GUIDANCE = Preset(
    "ablation-guidance", "Ablation: gradient guidance (the paper's Table 3)", "Table 3", "guidance", ("bigblue3",),
    (Variant("MacroDiff+ (HPWL + overlap)", PAPER_MODEL, paper="MacroDiff+ (HPWL + overlap)", reference=True,
             note="guidance `full` (the paper's: HPWL + overlap of the macros)"),
     Variant("overlap guidance only", PAPER_MODEL, tag="overlap", options={"guidance": "overlap"},
             paper="overlap guidance only", note="guidance `overlap`"),
     Variant("no guidance", PAPER_MODEL, tag="none", options={"guidance": "none"}, paper="no guidance",
             note="guidance `none`: the model alone"),
     Variant("cell-aware guidance", PAPER_MODEL, tag="cells", options={"guidance": "cells"},
             note="the product's guidance (`cells`) on the same checkpoint; not in the paper")),
    ("displacement", "hpwl"),
    description="one checkpoint (checkpoints/paper.pt), the guidance switched; displacement = the macro legalizer's")

RUNTIME = Preset(
    "runtime", "Runtime of macro placement generation (the paper's runtime table)", "Table 7 (appendix)", "runtime",
    ISPD2005,
    (Variant("DREAMPlace", "dreamplace-mixed", seeds=1, paper="DREAMPlace",
             note="its sample stage is the whole mixed-size run"),
     Variant("ChipDiffusion", paper="ChipDiffusion",
             note="the paper's figures only: the flow reads ChipDiffusion's published placements, which would time "
                  "a file read, not its inference"),
     Variant("MacroDiff+", PAPER_MODEL, paper="MacroDiff+"),
     Variant("MacroDiff+ cell-aware", "macrodiff", note="the product's configuration; not in the paper")),
    ("sample_seconds",), seeds=3,
    description="sample-stage wall seconds against the paper's (an NVIDIA RTX A6000 GPU); every stage's wall and "
                "CPU seconds, device, threads and load beside")

PRESETS = {p.name: p for p in (TABLE1, ABLATION_NOISE, ABLATION_BRANCHES, ABLATION_GUIDANCE, RUNTIME)}

ICCAD04 = ("ibm01", "ibm02", "ibm03", "ibm04", "ibm06")
# `macrodiff bench`'s flow columns (its instrument, not one of the paper's tables: not in PRESETS, so not a
# `flow paper` choice). The column names are the bench's; each runs in its method's own folder, so the bench's
# seeds are `flow table`'s. Its direct columns (unguided, macro-guidance-only) are no flow runs: macrodiff/bench.py.
MACRODIFF_BENCH = Preset(
    "macrodiff-bench", "MacroDiff+ sample quality and final HPWL per design (macrodiff bench)", "", "", ICCAD04,
    (Variant("macrodiff", "macrodiff", note="(b) the product: cell-aware guidance on checkpoints/default.pt"),
     Variant("macrodiff-paper", PAPER_MODEL, note="(b) the paper's guidance and architecture"),
     Variant("guidance-only", "guidance-only", note="(c) macrodiff's placement from the core centre, no model"),
     Variant("initial", "initial", note="(d) the design's own .pl"),
     Variant("chipdiffusion", CHIPDIFFUSION, note="(e) ChipDiffusion's published placement, where the baselines "
                                                    "folder has one"),
     Variant("mixed", "dreamplace-mixed", note="(f) one mixed-size placement run; its own seed count "
                                               "(--mixed-seeds)"),
     Variant("macrodiff-congestion", "macrodiff", tag="congestion", options={"congestion_rounds": 3},
             note="(b) macrodiff with the routability option: 3 rounds of RUDY-driven cell inflation")),
    ("hpwl",), seeds=5, description="macro-level HPWL and overlap of each sample, final HPWL after the flow")


def get_preset(name: str) -> Preset:
    if name not in PRESETS:
        raise FlowError(f"unknown preset {name!r} (known: {', '.join(PRESETS)})")
    return PRESETS[name]
