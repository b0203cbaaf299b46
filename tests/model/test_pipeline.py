"""The pose pipeline: the shipped checkpoints keep loading and give the same poses from each
start, and a pipeline is saved and loaded with both parts."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from sparsepose_lite.model import (
    STARTS,
    PipelineConfig,
    PosePipeline,
    load_model,
    load_with_refiner,
    save_model,
    shipped_checkpoint,
)
from sparsepose_lite.model.inference import SHIPPED_CHECKPOINT
from sparsepose_lite.model.pipeline import split_config
from sparsepose_lite.search import SearchConfig

from .conftest import tiny_config
from .shipped_poses import REFERENCE, REFINER, shipped_poses


@pytest.mark.skipif(
    not (SHIPPED_CHECKPOINT.exists() and REFINER.exists()), reason="no shipped checkpoint"
)
def test_the_shipped_checkpoints_give_the_same_poses_from_each_start():
    """The reference is the poses of the shipped checkpoint with the view head fine-tuned on
    downsampled and photo-like renders (commit c04efdc; its init poses are those of the
    checkpoint before, whose tensors outside the view head it keeps), made from the repository
    root with the current package:

        PYTHONPATH=$PWD python tests/model/shipped_poses.py
    """
    assert load_model(shipped_checkpoint()).starts == STARTS
    assert load_with_refiner(REFINER).starts == STARTS
    want = dict(np.load(REFERENCE))
    got = shipped_poses()
    assert sorted(got) == sorted(want) and len(got) == 16
    for key, poses in got.items():
        assert torch.allclose(
            torch.from_numpy(poses), torch.from_numpy(want[key]), atol=1e-5, rtol=0
        ), key


@pytest.mark.skipif(not SHIPPED_CHECKPOINT.exists(), reason="no shipped checkpoint")
def test_an_old_checkpoint_with_the_search_inside_the_model_config_is_converted(tmp_path):
    old = torch.load(SHIPPED_CHECKPOINT, weights_only=True)
    old["config"]["search"] = old.pop("search")  # the layout before the pipeline
    torch.save(old, tmp_path / "old.pt")
    pipe = load_model(tmp_path / "old.pt")
    assert pipe.config.search == SearchConfig.from_dict(old["config"]["search"])
    assert pipe.config == load_model(SHIPPED_CHECKPOINT).config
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


def test_the_search_ablations_switches_are_read_at_the_shipped_values_and_refused_at_others(
    tmp_path,
):
    old = {"n_points": 8, "search": {"gravity": "learned", "ground": "plane", "n_angles": 36}}
    assert split_config(old) == ({"n_points": 8}, {"n_angles": 36})
    assert split_config({}, {"gravity": "learned"}) == ({}, {})
    for name, value in (("gravity", "prior"), ("ground", "image")):
        with pytest.raises(ValueError, match=f"{name}='{value}' is no longer supported"):
            split_config({"search": {name: value}})
    # a checkpoint that stores them beside the model config loads, or names the file
    pipe = PosePipeline.build(PipelineConfig(tiny_config(), SearchConfig(n_angles=36)))
    save_model(pipe, tmp_path / "m.pt")
    ckpt = torch.load(tmp_path / "m.pt", weights_only=True)
    for value, ok in (("learned", True), ("prior", False)):
        torch.save({**ckpt, "search": {**ckpt["search"], "gravity": value}}, tmp_path / "old.pt")
        if ok:
            assert load_model(tmp_path / "old.pt").config == pipe.config
        else:
            with pytest.raises(ValueError, match="old.pt: bad config: gravity='prior'"):
                load_model(tmp_path / "old.pt")
