"""The pose pipeline: the shipped checkpoints keep loading and give the same poses from each
start, and a pipeline is saved and loaded with both parts."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
import torch

from sparsepose_lite.data.co3d import load_category
from sparsepose_lite.model import (
    STARTS,
    PipelineConfig,
    PosePipeline,
    load_model,
    load_with_refiner,
    predict_poses,
    save_model,
    shipped_checkpoint,
)
from sparsepose_lite.model.inference import SHIPPED_CHECKPOINT
from sparsepose_lite.model.pipeline import split_config
from sparsepose_lite.search import SearchConfig

from .conftest import tiny_config

SAMPLE = "data/synthetic/sample"
REFINER = SHIPPED_CHECKPOINT.with_name("sparsepose-quick-refiner-w6.pt")

# sha256 (first 16 hex digits) of the float32 bytes of R_steps then t_steps that
# predict_poses(..., return_steps=True) gave on frames 1, 3, 5 of each sequence, with one
# thread, before the search stage moved out of the model's config.
SHIPPED_POSES = {
    ("chair", "quick", "init"): "cf4793da022729b8",
    ("chair", "quick", "search"): "f61b98eb99c2c814",
    ("chair", "w6", "init"): "2ea006361ce124db",
    ("chair", "w6", "search"): "79c408113066a2ad",
    ("car", "quick", "init"): "09b881b603703dd9",
    ("car", "quick", "search"): "2f602c28f1db8fb6",
    ("car", "w6", "init"): "30c58d04a3a8f88c",
    ("car", "w6", "search"): "8f3f228710b9e952",
}


def _digest(out: dict[str, torch.Tensor]) -> str:
    data = np.ascontiguousarray(out["R_steps"].numpy()).tobytes()
    data += np.ascontiguousarray(out["t_steps"].numpy()).tobytes()
    return hashlib.sha256(data).hexdigest()[:16]


@pytest.mark.skipif(
    not (SHIPPED_CHECKPOINT.exists() and REFINER.exists()), reason="no shipped checkpoint"
)
def test_the_shipped_checkpoints_give_the_same_poses_from_each_start():
    models = {"quick": load_model(shipped_checkpoint()), "w6": load_with_refiner(REFINER)}
    assert all(m.starts == STARTS for m in models.values())
    got = {}
    for cat in ("chair", "car"):
        seq = load_category(SAMPLE, cat)[0]
        idx = [0, 2, 4]
        paths = [f"{SAMPLE}/{seq.frames[i].image_path}" for i in idx]
        for name, model in models.items():
            for start in STARTS:
                out = predict_poses(
                    model, paths, seq.K[idx], return_steps=True, search=start == "search"
                )
                got[(cat, name, start)] = _digest(out)
    assert got == SHIPPED_POSES


@pytest.mark.skipif(not SHIPPED_CHECKPOINT.exists(), reason="no shipped checkpoint")
def test_an_old_checkpoint_with_the_search_inside_the_model_config_is_converted(tmp_path):
    old = torch.load(SHIPPED_CHECKPOINT, weights_only=True)
    assert "search" in old["config"] and "search" not in old  # the layout before the pipeline
    pipe = load_model(SHIPPED_CHECKPOINT)
    assert pipe.config.search == SearchConfig.from_dict(old["config"]["search"])
    save_model(pipe, tmp_path / "new.pt")
    new = torch.load(tmp_path / "new.pt", weights_only=True)
    assert "search" not in new["config"] and new["search"] == pipe.config.search.to_dict()
    assert new["state_dict"].keys() == old["state_dict"].keys()
    again = load_model(tmp_path / "new.pt")
    assert again.config == pipe.config
    for k, v in again.flat_state_dict().items():
        assert torch.equal(v, pipe.flat_state_dict()[k]), k


def test_a_pipeline_round_trips_with_and_without_a_search_stage(tmp_path):
    for search in (None, SearchConfig(n_angles=36, offsets=0)):
        cfg = PipelineConfig(tiny_config(), search)
        pipe = PosePipeline.build(cfg)
        save_model(pipe, tmp_path / "m.pt")
        loaded = load_model(tmp_path / "m.pt")
        assert loaded.config == cfg
        assert loaded.starts == (STARTS if search else ("init",))
        for k, v in pipe.flat_state_dict().items():
            assert torch.equal(v, loaded.flat_state_dict()[k]), k


def test_a_frozen_search_stage_stays_in_eval_mode():
    pipe = PosePipeline.build(PipelineConfig(tiny_config(), SearchConfig()))
    pipe.search.requires_grad_(False)
    pipe.train()
    assert pipe.paper.training and not pipe.search.training


def test_a_removed_switch_is_read_at_its_one_value_and_refused_at_another():
    assert split_config({"rotation_update": "6d", "n_points": 8}) == ({"n_points": 8}, None)
    with pytest.raises(ValueError, match="rotation_update='axis_angle' is no longer supported"):
        split_config({"rotation_update": "axis_angle"})
