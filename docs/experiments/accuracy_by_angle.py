"""Pairwise accuracy, the angle the model predicts, and whether its axis or its angle is wrong,
against the true relative angle (log sections 14a, 14c and 16a).

    python docs/experiments/accuracy_by_angle.py MODEL [C ...]

Every pass of :func:`all_reference_poses` measures ``M[r, i] ~ R_i R_r^T`` for every ordered
pair; this tallies, per bin of the *true* relative angle, the fraction of those measurements
within 15 degrees, their median error, and the median (quartiles) of the angle the model
predicts. The third table splits each measurement into its axis (turned to point up, so a
flipped axis means a turn the wrong way) and its signed angle about that axis. Held-out
categories, whole orbit, uniform protocol.
"""

import os
import sys

import numpy as np
import torch

from sparsepose_lite.data.dataset import collate
from sparsepose_lite.model.inference import load_model
from sparsepose_lite.model.synchronise import all_reference_poses
from sparsepose_lite.model.yaw_head import rotation_axes, signed_yaw
from sparsepose_lite.rotations import geodesic_angle
from sparsepose_lite.train import heldout_dataset
from sparsepose_lite.train.monitor import to_model_batch

torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS", "2")))
model = load_model(sys.argv[1]).eval()
views = [int(v) for v in sys.argv[2:]] or [3, 5, 9]
edges = [0, 20, 40, 60, 90, 120, 150, 181]


def deg(Ra, Rb):
    return torch.rad2deg(geodesic_angle(Ra, Rb))


true, pred, err, axis_err, yaw_err, sign_differs = [], [], [], [], [], []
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
        eye = torch.eye(3).expand_as(gt)
        true.append(deg(gt, eye)[:, off].flatten())
        pred.append(deg(M, eye)[:, off].flatten())
        err.append(deg(M, gt)[:, off].flatten())
        # both axes pointed up, so the axis error ignores the turn's direction; the direction
        # is the sign of the signed angle
        cos_ax = (rotation_axes(M) * rotation_axes(gt)).sum(-1).clamp(-1, 1)
        axis_err.append(torch.rad2deg(torch.arccos(cos_ax))[:, off].flatten())
        d = torch.rad2deg(signed_yaw(M) - signed_yaw(gt))
        yaw_err.append(((d + 180) % 360 - 180)[:, off].flatten())
        sign_differs.append(
            (torch.sign(signed_yaw(M)) != torch.sign(signed_yaw(gt)))[:, off].flatten()
        )
true, pred, err, axis_err, yaw_err, signs = (
    torch.cat(x).numpy() for x in (true, pred, err, axis_err, yaw_err, sign_differs)
)
print(f"{'true angle':>12} {'pairs':>6} {'<15 deg':>8} {'median err':>10}  predicted (quartiles)")
for lo, hi in zip(edges[:-1], edges[1:], strict=True):
    sel = (true >= lo) & (true < hi)
    if sel.any():
        q = np.percentile(pred[sel], [25, 50, 75])
        print(
            f"{lo:>5}-{hi:<6} {sel.sum():>6} {100 * (err[sel] < 15).mean():>7.1f}% "
            f"{np.median(err[sel]):>9.1f}  {q[1]:6.1f} ({q[0]:5.1f}-{q[2]:5.1f})"
        )
print("corr(true, predicted angle) =", round(float(np.corrcoef(true, pred)[0, 1]), 3))

print()
print("axis (pointed up) within 20 deg; signed angle within 15 deg; turns the wrong way (signs")
print(
    "differ; meaningless near 0 and 180 deg); signed-angle error of the right-way turns (quantiles)"
)
for lo, hi in zip(edges[:-1], edges[1:], strict=True):
    sel = (true >= lo) & (true < hi)
    if sel.any():
        wrong_way = signs[sel]
        q = np.percentile(yaw_err[sel & ~signs], [10, 25, 50, 75, 90])
        print(
            f"{lo:>5}-{hi:<6} axis {100 * (axis_err[sel] < 20).mean():5.1f}%  "
            f"angle {100 * (np.abs(yaw_err[sel]) < 15).mean():5.1f}%  "
            f"wrong way {100 * wrong_way.mean():5.1f}%  " + " ".join(f"{v:6.1f}" for v in q)
        )
