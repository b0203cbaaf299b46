from __future__ import annotations

from pathlib import Path

import pytest
import torch

from sparsepose_lite.data import dataset as dataset_mod
from sparsepose_lite.data import generate as generate_mod
from sparsepose_lite.data import sequence_writer

from . import fake_world

torch.set_num_threads(1)


@pytest.fixture
def fake(monkeypatch):
    """Point the generator and the on-the-fly dataset at the analytic fake world."""
    monkeypatch.setattr(sequence_writer, "_world", lambda: fake_world)
    monkeypatch.setattr(dataset_mod, "_world", lambda: fake_world)
    return fake_world


@pytest.fixture(scope="session")
def fake_root(tmp_path_factory) -> Path:
    """A small CO3D-format root written by ``generate`` from the fake world (train + test)."""
    root = tmp_path_factory.mktemp("co3d_fake")
    old = sequence_writer._world
    sequence_writer._world = lambda: fake_world
    try:
        for split in ("train", "test"):
            generate_mod.generate(
                root,
                split,
                sequences_per_category=2,
                frames=12,
                image_size=48,
                seed=3,
                workers=1,
                progress=False,
            )
    finally:
        sequence_writer._world = old
    return root
