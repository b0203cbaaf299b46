"""The angle the model predicts for each pass measurement, against the true angle (log 14c).

python docs/experiments/predicted_vs_true_angle.py MODEL
"""

import sys

import numpy as np
import torch

from sparsepose_lite.data.dataset import collate
from sparsepose_lite.model.inference import load_model
from sparsepose_lite.model.synchronise import all_reference_poses
from sparsepose_lite.rotations import geodesic_angle
from sparsepose_lite.train import heldout_dataset
from sparsepose_lite.train.monitor import to_model_batch

torch.set_num_threads(1)
model = load_model(sys.argv[1]).eval()
T, P, E = [], [], []
for C in (3, 5, 9):
    ds = heldout_dataset(C, 8, model.cfg.image_size)
    for s in range(0, len(ds), 8):
        mb = to_model_batch(collate([ds[i] for i in range(s, min(len(ds), s + 8))]), "cpu")
        with torch.no_grad():
            M, _ = all_reference_poses(model, mb["images"], mb["K"], mb["mask"])
        R = mb["R"].float()
        gt = R[:, None] @ R[:, :, None].transpose(-1, -2)
        off = ~torch.eye(C, dtype=torch.bool)
        I = torch.eye(3).expand_as(gt)
        T.append(torch.rad2deg(geodesic_angle(gt, I))[:, off].flatten())
        P.append(torch.rad2deg(geodesic_angle(M, I))[:, off].flatten())
        E.append(torch.rad2deg(geodesic_angle(M, gt))[:, off].flatten())
T, P, E = (torch.cat(x).numpy() for x in (T, P, E))
edges = [0, 20, 40, 60, 90, 120, 150, 181]
print("true bin   n   median predicted angle  (IQR)   within15")
for lo, hi in zip(edges[:-1], edges[1:], strict=True):
    s = (T >= lo) & (T < hi)
    q = np.percentile(P[s], [25, 50, 75])
    print(
        f"{lo:3d}-{hi:3d} {s.sum():5d}  {q[1]:6.1f}  ({q[0]:5.1f}-{q[2]:5.1f})  "
        f"{100 * (E[s] < 15).mean():5.1f}"
    )
print("corr(true, predicted angle) =", round(float(np.corrcoef(T, P)[0, 1]), 3))
