"""Reference solutions of notebook 03's exercises (read by ``sparsepose_lite.exercises``)."""

import numpy as np
import torch

from sparsepose_lite.data.dataset import sample_frame_indices
from sparsepose_lite.rotations import geodesic_angle
from sparsepose_lite.world import sample_orbit


def look_at_t(R):
    """Exercise 1: t = e_z - R e_z (the centre c = -R^T t = e_z - R^T e_z is one unit behind
    (0, 0, 1) along the viewing direction R^T e_z)."""
    e_z = torch.tensor([0.0, 0.0, 1.0], dtype=R.dtype)
    return e_z - R[..., :, 2]


def _pairs_within(R, deg=15.0):
    i, j = torch.triu_indices(len(R), len(R), 1)
    rel = R[i] @ R[j].transpose(-1, -2)
    return float(
        (torch.rad2deg(geodesic_angle(rel, torch.eye(3, dtype=R.dtype))) < deg).double().mean()
    )


identity_floor = {}
for _window in (6, 15, 40):
    _shares = []
    for _k in range(30):
        _orbit = sample_orbit(1000 + _k, n_frames=100)
        _idx = sample_frame_indices(100, 5, np.random.default_rng(_k), "random", _window)
        _shares.append(_pairs_within(_orbit.R[_idx.tolist()].double()))
    identity_floor[_window] = float(np.mean(_shares))
"""Exercise 2: the share of true pairs within 15 degrees, per window."""


def to_view0_frame(R, order):
    """Exercise 3: R_i R_0^T for view i = order[j], in the order of the views."""
    k = list(order).index(0)
    out = torch.empty_like(R)
    for j, view in enumerate(order):
        out[view] = R[j] @ R[k].transpose(-1, -2)
    return out
