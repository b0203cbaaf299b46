"""Reference solutions of notebook 04's exercises (read by ``sparsepose_lite.exercises``)."""

import torch

from sparsepose_lite.cameras import camera_centers, project
from sparsepose_lite.model.refiner import sample_ball


def all_visible(c, r, K, R, t):
    """Exercise 1: the fraction of 1,000 ball points in front of and inside all five views."""
    pts = sample_ball(c, r / 2, 1000, torch.Generator().manual_seed(2))
    uv, depth = project(pts[0][None], K[0], R[0], t[0])  # (5, 1000, 2), (5, 1000)
    inside = (depth > 0) & (uv >= -0.5).all(-1) & (uv <= 63.5).all(-1)
    return float(inside.all(0).double().mean())


def centre_moves(R, t):
    """Exercise 2: how far the camera centre moves for R dR and for dR R, t kept."""
    from sparsepose_lite.rotations import axis_angle_to_matrix

    dR = axis_angle_to_matrix(torch.tensor([0.0, 0.2, 0.0]))
    before = camera_centers(R, t)
    return {
        "right": float((camera_centers(R @ dR, t) - before).norm()),
        "left": float((camera_centers(dR @ R, t) - before).norm()),
    }


def long_run(model, cfg, errors_over_steps):
    """Exercise 3: 12 refinement steps from sigma = 17.5 deg starts on the 6-frame batch."""
    from sparsepose_lite.data.dataset import collate, to_model_batch
    from sparsepose_lite.data.heldout import heldout_dataset

    ds = heldout_dataset(5, 4, cfg.image_size, frame_window=6, seed=21)
    batch = to_model_batch(collate([ds[i] for i in range(len(ds))]), "cpu")
    model.refiner.cfg = cfg.replace(refine_steps=12)
    try:
        med = errors_over_steps(batch, 17.5)
    finally:
        model.refiner.cfg = cfg
    return [float(x) for x in med.quantile(0.5, dim=-1)]
