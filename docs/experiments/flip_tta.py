"""Mirrored pairs as a test-time augmentation (log section 16d).

    python docs/experiments/flip_tta.py MODEL

Mirroring every image horizontally (``cx -> W - 1 - cx``) mirrors the world, and a relative
rotation ``R`` becomes ``F R F`` with ``F = diag(-1, 1, 1)``. So the passes on the mirrored
images, mapped back, are a second measurement of every pair. This scores the measurements, their
chordal average, and synchronisation of either (held-out, whole orbit, 8 x 8 x C = 3, 5, 9).
"""

import os
import sys

import numpy as np
import torch

from sparsepose_lite.data.dataset import collate
from sparsepose_lite.metrics import pairwise_rotation_errors
from sparsepose_lite.model.inference import load_model
from sparsepose_lite.model.synchronise import (
    all_reference_poses,
    project_to_rotation,
    synchronise_rotations,
)
from sparsepose_lite.rotations import geodesic_angle
from sparsepose_lite.train import heldout_dataset
from sparsepose_lite.train.monitor import to_model_batch

torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS", "2")))
model = load_model(sys.argv[1]).eval()
F = torch.diag(torch.tensor([-1.0, 1.0, 1.0]))
EDGES = [0, 20, 40, 60, 90, 120, 150, 181]


def deg(A, B):
    return torch.rad2deg(geodesic_angle(A, B))


err = {"measured": [], "mirrored": [], "average": []}
true, between = [], []
rra = {"one pass": [], "synchronised": [], "average, one pass": [], "average, synchronised": []}
for C in (3, 5, 9):
    ds = heldout_dataset(C, 8, model.cfg.image_size)
    for s in range(0, len(ds), 8):
        mb = to_model_batch(collate([ds[i] for i in range(s, min(len(ds), s + 8))]), "cpu")
        K_mirror = mb["K"].clone()
        K_mirror[..., 0, 2] = (mb["images"].shape[-1] - 1) - K_mirror[..., 0, 2]
        with torch.no_grad():
            M, _ = all_reference_poses(model, mb["images"], mb["K"], mb["mask"])
            Mm, _ = all_reference_poses(model, mb["images"].flip(-1), K_mirror, mb["mask"])
        Mm = F @ Mm @ F  # back to the real world
        Ma = project_to_rotation((M + Mm) / 2)
        R = mb["R"].float()
        gt = R[:, None] @ R[:, :, None].transpose(-1, -2)  # gt[b, r, i] = R_i R_r^T
        off = ~torch.eye(C, dtype=torch.bool)
        true.append(deg(gt, torch.eye(3).expand_as(gt))[:, off].flatten())
        between.append(deg(M, Mm)[:, off].flatten())
        for name, X in (("measured", M), ("mirrored", Mm), ("average", Ma)):
            err[name].append(deg(X, gt)[:, off].flatten())
        final = {
            "one pass": M[:, 0],
            "synchronised": synchronise_rotations(M, mb["mask"]),
            "average, one pass": Ma[:, 0],
            "average, synchronised": synchronise_rotations(Ma, mb["mask"]),
        }
        for name, X in final.items():
            for b in range(X.shape[0]):
                rra[name].append(
                    float((pairwise_rotation_errors(X[b], R[b])[0] < 15).float().mean())
                )
true, between = torch.cat(true).numpy(), torch.cat(between).numpy()
bins = list(zip(EDGES[:-1], EDGES[1:], strict=True))
print("within 15 deg, by true angle:  " + " ".join(f"{lo:>5}" for lo, _ in bins))
for name, e in err.items():
    e = torch.cat(e).numpy()
    cells = " ".join(f"{100 * (e[(true >= lo) & (true < hi)] < 15).mean():5.1f}" for lo, hi in bins)
    print(f"{name:<30}{cells}")
cells = " ".join(f"{np.median(between[(true >= lo) & (true < hi)]):5.1f}" for lo, hi in bins)
print(f"{'median angle measured-mirrored':<30}{cells}")
print(
    "whole orbit RRA@15 (mean of C = 3, 5, 9):",
    "  ".join(f"{k} {100 * np.mean(v):.1f}" for k, v in rra.items()),
)
