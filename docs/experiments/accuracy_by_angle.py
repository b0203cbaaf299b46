"""Pairwise accuracy against the true relative angle (log section 14).

    python docs/experiments/accuracy_by_angle.py MODEL [C ...]

Every pass of :func:`all_reference_poses` measures ``M[r, i] ~ R_i R_r^T`` for every ordered
pair; this tallies, per bin of the *true* relative angle, the fraction of those measurements
within 15 degrees (and the median error). Held-out categories, whole orbit, uniform protocol.
"""

import sys

import numpy as np
import torch

from sparsepose_lite.data.dataset import collate
from sparsepose_lite.model.inference import load_model
from sparsepose_lite.model.synchronise import all_reference_poses
from sparsepose_lite.train import RunConfig, heldout_dataset
from sparsepose_lite.train.monitor import to_model_batch

torch.set_num_threads(int(__import__("os").environ.get("OMP_NUM_THREADS", "2")))
model = load_model(sys.argv[1]).eval()
views = [int(v) for v in sys.argv[2:]] or [3, 5, 9]
cfg = RunConfig()
edges = [0, 20, 40, 60, 90, 120, 150, 181]


def angle_deg(Ra, Rb):
    cos = ((Ra.transpose(-1, -2) @ Rb).diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2
    return torch.rad2deg(torch.arccos(cos.clamp(-1, 1)))


true_all, err_all = [], []
for C in views:
    ds = heldout_dataset(C, 8, model.cfg.image_size)
    for start in range(0, len(ds), 8):
        batch = collate([ds[i] for i in range(start, min(len(ds), start + 8))])
        mb = to_model_batch(batch, "cpu")
        with torch.no_grad():
            M, _ = all_reference_poses(model, mb["images"], mb["K"], mb["mask"])
        R = mb["R"].float()  # (B, C, 3, 3), w2c
        gt = R[:, None] @ R[:, :, None].transpose(-1, -2)  # gt[b, r, i] = R_i R_r^T
        off = ~torch.eye(C, dtype=torch.bool)
        true = angle_deg(torch.eye(3).expand_as(gt), gt)[:, off]
        err = angle_deg(M, gt)[:, off]
        true_all.append(true.flatten())
        err_all.append(err.flatten())
true_all = torch.cat(true_all).numpy()
err_all = torch.cat(err_all).numpy()
print(f"{'true angle':>12} {'pairs':>6} {'<15 deg':>8} {'median err':>10}")
for lo, hi in zip(edges[:-1], edges[1:], strict=True):
    sel = (true_all >= lo) & (true_all < hi)
    if sel.any():
        print(
            f"{lo:>5}-{hi:<6} {sel.sum():>6} {100 * (err_all[sel] < 15).mean():>7.1f}% "
            f"{np.median(err_all[sel]):>9.1f}"
        )
