"""The committed checkpoint loads and does what its model card says (on a small held-out set)."""

from pathlib import Path

import pytest
import torch

import sparsepose_lite
from sparsepose_lite.model.inference import load_model
from sparsepose_lite.train import RunConfig, evaluate_model

CKPT = Path(sparsepose_lite.__file__).parent / "checkpoints" / "sparsepose-quick.pt"


@pytest.mark.skipif(not CKPT.exists(), reason="no shipped checkpoint")
def test_shipped_checkpoint_beats_the_identity_floor_on_medium_baselines():
    torch.manual_seed(0)
    model = load_model(CKPT)
    state = torch.load(CKPT, weights_only=True)
    assert state["step"] > 0 and "run_config" in state  # trained by this code, recipe beside it
    cfg = RunConfig(eval_sequences=2, eval_views=(5,))
    ours = evaluate_model(model, cfg, "cpu", frame_window=40)

    class Identity(torch.nn.Module):
        def forward(self, images, K, mask, generator=None):
            B, C = mask.shape
            R, t = torch.eye(3).expand(B, C, 3, 3), torch.zeros(B, C, 3)
            return {"R": R, "t": t, "R_init": R, "t_init": t}

    floor = evaluate_model(Identity(), cfg, "cpu", frame_window=40)
    # model card: 51.6 % vs the identity floor's 22.9 % (64 sequences); here 16 sequences
    assert ours["rra@15"] > floor["rra@15"] + 0.15, (ours["rra@15"], floor["rra@15"])
    assert ours["cc@0.2"] > floor["cc@0.2"] + 0.3


@pytest.mark.skipif(not CKPT.exists(), reason="no shipped checkpoint")
def test_synchronising_the_reference_passes_beats_one_pass_on_the_whole_orbit():
    from sparsepose_lite.model import shipped_checkpoint

    assert shipped_checkpoint() == CKPT
    model = load_model(CKPT)
    cfg = RunConfig(eval_sequences=3, eval_views=(9,))
    res = evaluate_model(model, cfg, "cpu", synchronise=True)
    # docs/learnability.md section 10: 18.1 -> 29.1 % at C = 9 (64 sequences); here 24
    assert res["sync_rra@15"] > res["rra@15"] + 0.04, (res["sync_rra@15"], res["rra@15"])


@pytest.mark.skipif(not CKPT.exists(), reason="no shipped checkpoint")
def test_the_shipped_search_stage_beats_the_regression_on_the_whole_orbit():
    """The model card's search rows: the search's poses well above the regression's on full
    frames of held-out whole-orbit sequences (full protocol: 52.6 against 14.3 % at C = 5)."""
    from sparsepose_lite.evaluation import heldout_metrics
    from sparsepose_lite.evaluation.heldout import search_pose_sets

    model = load_model(CKPT)
    assert model.search is not None and state_has_view_head_recipe()
    search = heldout_metrics(
        search_pose_sets(model, refine=False), (5,), 1, image_size=64, full_frames=True
    )
    regression = heldout_metrics(model, (5,), 1)
    assert search["init_rra@15"] > regression["rra@15"] + 0.15, (search, regression)


def state_has_view_head_recipe() -> bool:
    state = torch.load(CKPT, weights_only=True)
    return state["view_head_step"] > 0 and "steps" in state["view_head_config"]
