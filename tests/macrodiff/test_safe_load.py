"""Checkpoints and dataset files are read with weights_only=True: a crafted pickle runs no code."""

from __future__ import annotations

import pickle

import pytest

from macrodiff.checkpoint import load_checkpoint
from macrodiff.dataset import load_dataset
from macrodiff.errors import CheckpointError, MacroDiffError


class _Payload:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):  # unpickling would create the marker file
        return (open, (str(self.marker), "w"))


def test_crafted_checkpoint_is_refused(tmp_path):
    marker = tmp_path / "pwned"
    ck = tmp_path / "evil.pt"
    with open(ck, "wb") as f:
        pickle.dump({"format": "macrodiff-ckpt-1", "config": _Payload(marker)}, f)
    with pytest.raises(CheckpointError, match=r"evil\.pt: cannot read checkpoint safely \(weights_only\)"):
        load_checkpoint(ck)
    assert not marker.exists()


def test_crafted_dataset_file_is_refused(tmp_path):
    marker = tmp_path / "pwned"
    (tmp_path / "d1").mkdir()
    f = tmp_path / "d1" / "v0000.pt"
    with open(f, "wb") as fh:
        pickle.dump({"graph": _Payload(marker)}, fh)
    with pytest.raises(MacroDiffError, match=r"v0000\.pt: cannot read dataset file safely"):
        load_dataset(tmp_path)
    assert not marker.exists()


def test_shipped_checkpoint_loads_safely():
    from macrodiff.method import DEFAULT_CKPT

    model, sched, ck = load_checkpoint(DEFAULT_CKPT)
    assert ck["step"] > 0 and model.num_parameters() > 0
