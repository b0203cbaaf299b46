"""The search stage end to end on rendered frames, with the true per-view geometry in place of
the view head (what the head is trained to predict), and the view head's labels."""

import math

import torch

from sparsepose_lite.metrics import camera_metrics
from sparsepose_lite.search.stage import GroundYawSearch, SearchConfig
from sparsepose_lite.search.view_head import foot_in_camera, view_targets
from sparsepose_lite.world import make_sequence


def _truth(out, ground_z):
    y = view_targets(out["K"], out["R"], out["t"], ground_z)
    return {"up": y["up"].double(), "foot": y["foot"].double(), "object_prob": out["mask"].float()}


def test_with_the_true_geometry_the_search_recovers_wide_baselines():
    seq = make_sequence("chair", seed=11, n_frames=100, image_size=64)
    frames = [3, 27, 52, 80, 95]  # spread over the whole orbit
    out = seq.render(frames)
    stage = GroundYawSearch(SearchConfig(offsets=1))
    truth = _truth(out, seq.scene.surroundings.ground_z)
    stage.view_geometry = lambda images, K: truth
    found = stage(out["rgb"], out["K"])
    m = camera_metrics(found["R"], found["t"], out["R"].double(), out["t"].double())
    assert m["rra@10"] == 1.0 and m["cc@0.1"] == 1.0


def test_view_targets_and_foot_in_camera_agree():
    seq = make_sequence("mug", seed=2, n_frames=20, image_size=64)
    out = seq.render([0, 7, 13])
    y = view_targets(out["K"], out["R"], out["t"], seq.scene.surroundings.ground_z)
    foot = foot_in_camera(y["foot_px"].double(), y["log_depth"].double(), out["K"].double())
    assert torch.allclose(foot, y["foot"].double(), atol=1e-5)
    # the foot is the ground point under the object's centre: world (0, 0, ground_z)
    R, t = out["R"].double(), out["t"].double()
    world = (R.transpose(1, 2) @ (foot - t)[..., None])[..., 0]
    assert torch.allclose(world[:, :2], torch.zeros(3, 2, dtype=torch.float64), atol=1e-5)
    assert math.isclose(float(world[0, 2]), seq.scene.surroundings.ground_z, abs_tol=1e-5)
