"""Reference solutions of notebook 06's exercises (read by ``sparsepose_lite.exercises``)."""

import numpy as np
import torch

from sparsepose_lite.cameras import camera_centers
from sparsepose_lite.data.dataset import sample_frame_indices
from sparsepose_lite.metrics import camera_metrics
from sparsepose_lite.rotations import geodesic_angle
from sparsepose_lite.world import sample_orbit


def my_rra(R_pred, R_gt, theta_deg):
    """Exercise 1: every pair i < j at once; the relative rotations' geodesic angles."""
    i, j = torch.triu_indices(len(R_gt), len(R_gt), offset=1)
    rel_pred = R_pred[i] @ R_pred[j].transpose(-1, -2)
    rel_gt = R_gt[i] @ R_gt[j].transpose(-1, -2)
    return float((torch.rad2deg(geodesic_angle(rel_pred, rel_gt)) < theta_deg).double().mean())


def _centroid_distances():
    out = []
    for k in range(30):
        o = sample_orbit(1000 + k, n_frames=100)
        idx = sample_frame_indices(100, 3, np.random.default_rng(k)).tolist()
        c = camera_centers(o.R[idx].double(), o.t[idx].double())
        d = (c - c.mean(0)).norm(dim=-1)
        out.append(float(d.min() / d.max()))  # the scene scale is the largest of them
    return out


#: Exercise 2: the nearest true centre's distance from the centroid, in scene scales.
centroid_distances = _centroid_distances()


def t_by_reference(R_pred, t_pred, R_gt, t_gt):
    """Exercise 3: t@0.2 with each camera moved to the front of both pose sets."""
    C = len(R_gt)
    values = []
    for k in range(C):
        order = [k] + [i for i in range(C) if i != k]
        values.append(
            camera_metrics(R_pred[order], t_pred[order], R_gt[order], t_gt[order])["t@0.2"]
        )
    return values
