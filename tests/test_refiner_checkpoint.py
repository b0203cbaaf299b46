"""The companion refiner checkpoint loads and corrects perturbed poses on short arcs (its card)."""

import json

import pytest
import torch

from sparsepose_lite.data.dataset import collate, to_model_batch
from sparsepose_lite.data.heldout import heldout_dataset
from sparsepose_lite.model.inference import shipped_checkpoint
from sparsepose_lite.model.refiner_checkpoint import load_with_refiner
from sparsepose_lite.model.start_poses import perturb_poses
from sparsepose_lite.rotations import geodesic_angle

CKPT = shipped_checkpoint().with_name("sparsepose-quick-refiner-w6.pt")


@pytest.mark.skipif(not CKPT.exists(), reason="no companion refiner checkpoint")
def test_companion_refiner_lowers_the_error_from_perturbed_starts_on_short_arcs():
    state = torch.load(CKPT, weights_only=True)
    assert state["step"] > 0 and json.loads(state["run_config"])["train_only"] == ["refiner"]
    model = load_with_refiner(CKPT)
    assert CKPT.stat().st_size < 4_000_000  # the refiner alone, not a whole model
    ds = heldout_dataset(5, 1, model.cfg.image_size, frame_window=6, seed=7)  # 8 sequences
    batch = to_model_batch(collate([ds[i] for i in range(len(ds))]), "cpu")
    start = perturb_poses(
        batch["R"], batch["t"], batch["mask"], 20.0, 0.0, torch.Generator().manual_seed(3)
    )
    with torch.no_grad():
        out = model(
            batch["images"],
            batch["K"],
            batch["mask"],
            torch.Generator().manual_seed(4),
            start=start,
        )
    err = torch.rad2deg(geodesic_angle(out["R_steps"], batch["R"][None]))[:, :, 1:]  # (T+1, B, C-1)
    before, after = err[0].median(-1).values, err[-1].median(-1).values  # per sequence
    # card: 7.8 -> 1.8 deg from sigma = 17.5 deg (32 sequences), lower on 97 % of them; the
    # shipped refiner: 13.1 -> 13.1 deg here (8 sequences), this one 13.1 -> 1.9
    assert float(after.median()) < 0.5 * float(before.median()), (before, after)
    assert float((after < before).double().mean()) >= 0.875, (before, after)
