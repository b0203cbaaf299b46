"""The held-out scores (training's ``metrics.csv``, the model card, the notebooks): the same
numbers as before they were one helper, and the same from a model and from its pose sets."""

import json
from pathlib import Path

import pytest
import torch

from sparsepose_lite.evaluation import heldout_metrics, model_pose_sets
from sparsepose_lite.model import load_model, shipped_checkpoint
from sparsepose_lite.train import RunConfig, evaluate_model

# train.evaluate_model(shipped model, RunConfig(eval_sequences=2, eval_views=(3, 5)), "cpu",
# frame_window=15, synchronise=True), computed by the package before the loop became
# heldout_metrics (keys in the order evaluate_model returned them)
AT_MAIN = json.loads((Path(__file__).parent / "heldout_at_main.json").read_text())


@pytest.fixture(scope="module")
def model():
    return load_model(shipped_checkpoint())


def test_the_same_numbers_and_keys_as_before(model):
    cfg = RunConfig(eval_sequences=2, eval_views=(3, 5))
    res = evaluate_model(model, cfg, "cpu", frame_window=15, synchronise=True)
    assert list(res) == list(AT_MAIN)  # metrics.csv's columns, in order
    for k, v in AT_MAIN.items():
        assert res[k] == pytest.approx(v, abs=1e-9), k
    assert res["sync_rra@15"] != res["rra@15"]  # the pose sets differ: a test that can fail
    assert not model.training


def test_a_function_of_the_batch_scores_like_the_model(model):
    kw = dict(views=(3,), sequences=1, frame_window=15)
    ours = heldout_metrics(model, **kw)
    sets = model_pose_sets(model)
    model.eval()
    theirs = heldout_metrics(lambda batch, gen: {"mine": sets(batch, gen)[""]}, image_size=64, **kw)
    assert {k: v for k, v in ours.items() if not k.startswith("init_")} == {
        k.removeprefix("mine_"): v for k, v in theirs.items()
    }
    # the identity guess on the same sequences: the floor, below the model
    floor = heldout_metrics(
        lambda b, gen: {"": (torch.eye(3).expand(*b["mask"].shape, 3, 3), 0 * b["t"])},
        image_size=64,
        **kw,
    )
    assert floor["rra@15"] < ours["rra@15"]
    with pytest.raises(ValueError, match="image_size"):
        heldout_metrics(lambda b, gen: {}, **kw)
