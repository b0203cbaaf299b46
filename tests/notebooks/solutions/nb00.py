"""Reference solutions of notebook 00's exercises (read by ``sparsepose_lite.exercises``)."""

import torch

from sparsepose_lite.data import CO3DDataset
from sparsepose_lite.metrics import camera_metrics
from sparsepose_lite.model import predict_poses
from sparsepose_lite.rotations import geodesic_angle


def rra_9(model, sample):
    """Exercise 1: all 9 frames of the robot sequence, one pass."""
    views = CO3DDataset(sample, categories=["robot"], num_views=9, image_size=64, mode="eval")[0]
    pred = predict_poses(model, views["images"], views["K"])
    return camera_metrics(pred["R"], pred["t"], views["R"], views["t"])["rra@15"]


def worst_camera(R_pred, R_true):
    """Exercise 2: the largest canonical rotation error (camera 0 is exact by construction)."""
    return int(torch.argmax(geodesic_angle(R_pred.double(), R_true.double())))
