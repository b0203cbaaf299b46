"""The poses the shipped checkpoints give on the sample data, from each start: what
``test_pipeline.py`` compares with the reference ``shipped_poses.npz`` this script writes.

    PYTHONPATH=$PWD python tests/model/shipped_poses.py

(from the repository root). The reference is the poses of the shipped checkpoint with the view
head fine-tuned on downsampled and photo-like renders, as committed in c04efdc; the script uses
only functions the current package has.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch

from sparsepose_lite.data.co3d import load_category
from sparsepose_lite.model import load_model, load_with_refiner, predict_poses
from sparsepose_lite.model.inference import SHIPPED_CHECKPOINT

SAMPLE = "data/synthetic/sample"
REFINER = SHIPPED_CHECKPOINT.with_name("sparsepose-quick-refiner-w6.pt")
REFERENCE = Path(__file__).with_name("shipped_poses.npz")


def shipped_poses() -> dict[str, np.ndarray]:
    """``R_steps`` and ``t_steps`` of ``predict_poses(..., return_steps=True)`` on frames 1, 3, 5
    of the first sequence of the sample's chair and car, for the shipped checkpoint
    (``quick``) and it with the companion refiner (``w6``), from each start, keyed
    ``"{category}/{model}/{start}/{R_steps|t_steps}"`` (float32)."""
    models = {"quick": load_model(SHIPPED_CHECKPOINT), "w6": load_with_refiner(REFINER)}
    out: dict[str, np.ndarray] = {}
    for cat in ("chair", "car"):
        seq = load_category(SAMPLE, cat)[0]
        idx = [0, 2, 4]
        paths = [f"{SAMPLE}/{seq.frames[i].image_path}" for i in idx]
        for name, model in models.items():
            for start in ("init", "search"):
                got = predict_poses(
                    model, paths, seq.K[idx], return_steps=True, search=start == "search"
                )
                for key in ("R_steps", "t_steps"):
                    out[f"{cat}/{name}/{start}/{key}"] = got[key].numpy().astype(np.float32)
    return out


if __name__ == "__main__":
    torch.set_num_threads(min(2, os.cpu_count() or 1))  # as tests/conftest.py
    np.savez_compressed(REFERENCE, **shipped_poses())
