"""The paper's experiments as presets (`flow paper NAME`, alias `flow table --preset NAME`)."""

from flow.presets.definitions import CHECKPOINTS, PRESETS, Preset, Variant, get_preset

__all__ = ["CHECKPOINTS", "PRESETS", "Preset", "Variant", "get_preset"]
